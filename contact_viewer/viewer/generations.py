"""The generations of a tune session in the viewer: each on its own entities, logged once.

A generation (``session.tuning.Generation``) is what ``contact-viewer tune`` shows between
two changes: the two threshold lines and the interval lane. :class:`GenerationLogger` logs
generation g once, when it first becomes current, on entities of its own
(``paths.tune_threshold(g, "T_contact")``, ``paths.tune_threshold(g, "T_non_contact")``,
``paths.tune_lane(g)``), at the true times (the threshold lines from the audio's first
sample to its last envelope value, :data:`THRESHOLD_POINTS` points each). What is seen is
the layout's job: after each change the logger sends the layout made by
``layout(current, previous, moved)`` (``blueprints.build(..., tune=...)``), whose views show
the current generation, the previous one dimmed and marked ``(previous)``, and leave every
other generation out. ``moved`` names the previous
generation's thresholds that differ from the current ones: only those are shown (and in the
legend); a threshold an edit or a parameter such as ``delta_min_s`` did not move would only
hide under the current line and leave a stale ``(previous)`` entry in the legend. Nothing is
logged again, nothing at shifted times: the recording holds each generation exactly as it
was shown.

E(t) depends only on ``smoothing_s``: each smoothing window gets one entity
(``paths.envelope(smoothing_s)``; the first is ``log_bag``'s ``/audio/envelope/E``), logged
once, and only the current one is visible (static ``SeriesLines(visible_series=...)``).
Each threshold line and E(t) also has a dB twin (``paths.tune_threshold_db``,
``paths.envelope_db``, ``20 log10``) for the layout's dB envelope view.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import rerun as rr

from blueprints import paths
from contact_viewer.session.timebase import Timebase
from contact_viewer.session.tuning import Generation, TuneChange
from contact_viewer.viewer import log, strip

#: Style of the current generation's threshold lines: (legend name, colour): the colours of
#: ``log_bag``'s lines (the layout dims the same for the previous generation's).
THRESHOLD_STYLE: dict[str, tuple[str, tuple[int, int, int]]] = {
    "T_contact": ("T_contact", log.SERIES_COLORS["T_contact"]),
    "T_non_contact": ("T_non-contact", log.SERIES_COLORS["T_non-contact"]),
}

#: Points of each threshold line, evenly spaced from the audio's first sample to its last
#: envelope value (a dotted line when drawn as points, at any bag length).
THRESHOLD_POINTS = 240

#: Makes the layout for (current generation, previous generation or None, the previous
#: generation's thresholds to show: names of :data:`blueprints.paths.THRESHOLD_NAMES`).
LayoutMaker = Callable[[int, int | None, tuple[str, ...]], Any]


def moved_thresholds(current: Generation, previous: Generation | None) -> tuple[str, ...]:
    """The thresholds (``paths.THRESHOLD_NAMES``) whose value differs between ``previous``
    and ``current``: the previous lines worth showing. None before the first change."""
    if previous is None:
        return ()
    values = {"T_contact": (previous.t_contact, current.t_contact),
              "T_non_contact": (previous.t_non_contact, current.t_non_contact)}
    return tuple(n for n in paths.THRESHOLD_NAMES if values[n][0] != values[n][1])


class GenerationLogger:
    """Logs each generation once on its own entities and sends the layout that shows it.

    Args:
        rec: the recording (``log_bag`` has logged the bag into it).
        timebase: the bag's (interval times are seconds from its first message, envelope
            times seconds from the audio's first sample).
        smoothing_s: the smoothing window of the E(t) ``log_bag`` logged on
            ``paths.AUDIO_ENVELOPE``, seconds.
        layout: makes the layout to send after each change (None: send none; every
            generation then stays visible).
    """

    def __init__(self, rec: rr.RecordingStream, timebase: Timebase, *, smoothing_s: float,
                 layout: LayoutMaker | None = None) -> None:
        self.rec = rec
        self.timebase = timebase
        self.layout = layout
        self.logged: set[int] = set()
        self._envelopes: dict[float, str] = {smoothing_s: paths.AUDIO_ENVELOPE}
        self._db_envelopes: dict[float, str] = {smoothing_s: paths.AUDIO_ENVELOPE_DB}
        self._visible_envelope = smoothing_s

    def __call__(self, change: TuneChange) -> None:
        """Show a change (a ``TuningSession`` listener)."""
        self.show(change.current, change.previous)

    def show(self, current: Generation, previous: Generation | None = None) -> None:
        """Show ``current`` (logged now unless it was before), ``previous`` beside it."""
        if current.number not in self.logged:
            self._log_generation(current)
        if previous is not None and previous.number not in self.logged:
            self._log_generation(previous)
        self._show_envelope(current)
        if self.layout is not None:
            # Before the first change the previous view shows the opening generation too (no
            # change yet), not an empty view with the viewer's "no state data" hint.
            before = previous if previous is not None else current
            self.rec.send_blueprint(
                self.layout(current.number, before.number, moved_thresholds(current, previous)),
                make_active=True, make_default=True)
        self.rec.flush()

    def _log_generation(self, generation: Generation) -> None:
        result = generation.result
        last_s = float(result.envelope_times_s[-1]) if result.envelope.size else 0.0
        # Evenly spaced points, not only the two ends: the layout draws the previous
        # generation's lines as points (dotted), which two points would not show.
        times_s = np.linspace(0.0, last_s, THRESHOLD_POINTS)
        span = log.timestamps(self.timebase.audio_s_to_ns(times_s), self.timebase.start_ns)
        for name, value in (("T_contact", result.t_contact),
                            ("T_non_contact", result.t_non_contact)):
            entity = paths.tune_threshold(generation.number, name)
            label, color = THRESHOLD_STYLE[name]
            self.rec.log(entity, rr.SeriesLines(names=label, colors=color, widths=1.5),
                         static=True)
            self.rec.send_columns(entity, indexes=span, columns=rr.Scalars.columns(
                scalars=np.full(THRESHOLD_POINTS, value, dtype=np.float64)))
            db_entity = paths.tune_threshold_db(generation.number, name)  # the dB view's
            self.rec.log(db_entity, rr.SeriesLines(names=f"{label} (dB)", colors=color,
                                                   widths=1.5), static=True)
            self.rec.send_columns(db_entity, indexes=span, columns=rr.Scalars.columns(
                scalars=np.full(THRESHOLD_POINTS, log.to_db(np.asarray([value]))[0])))
        lane = paths.tune_lane(generation.number)
        log.log_state_configuration(self.rec, lane)
        times, states = log.state_changes(generation.segments, self.timebase)
        if times:
            self.rec.send_columns(lane, indexes=log.timestamps(times, self.timebase.start_ns),
                                  columns=rr.StateChange.columns(state=states))
        # Its intervals in the events list (the layout shows the current generation's only).
        log.log_interval_events(self.rec, generation.segments, self.timebase,
                                paths.tune_events(generation.number))
        # On the aligned strip twice: at the truth's level (shown while it is the current
        # generation) and, dimmed, at the previous one's (shown while it is the previous).
        on_strip = paths.strip_tune_lane(generation.number)
        strip.log_lane(self.rec, on_strip, times, states, self.timebase.start_ns,
                       level=strip.LANE_LEVELS[paths.strip_lane(paths.SEGMENTS_AUTO)],
                       name=f"generation {generation.number}")
        strip.log_lane(self.rec, f"{on_strip}/previous", times, states, self.timebase.start_ns,
                       level=strip.LANE_LEVELS["previous"],
                       name=f"previous: generation {generation.number}",
                       palette=strip.dimmed(strip.lane_palette()))
        self.logged.add(generation.number)

    def _show_envelope(self, generation: Generation) -> None:
        result = generation.result
        smoothing = result.params.smoothing_s
        if smoothing == self._visible_envelope:
            return
        entity = self._envelopes.get(smoothing)
        if entity is None:
            entity = paths.envelope(smoothing)
            self.rec.log(entity, rr.SeriesLines(names=f"E(t), smoothing {smoothing * 1e3:g} ms",
                                                colors=log.SERIES_COLORS["E(t)"], widths=1.5),
                         static=True)
            env_ns = self.timebase.audio_s_to_ns(result.envelope_times_s)
            self.rec.send_columns(entity, indexes=log.timestamps(env_ns, self.timebase.start_ns),
                                  columns=rr.Scalars.columns(
                                      scalars=result.envelope.astype(np.float64)))
            self._envelopes[smoothing] = entity
            db_entity = paths.envelope_db(smoothing)  # the same in dB, for the dB view
            self.rec.log(db_entity, rr.SeriesLines(
                names=f"E(t) (dB), smoothing {smoothing * 1e3:g} ms",
                colors=log.SERIES_COLORS["E(t)"], widths=1.5), static=True)
            self.rec.send_columns(db_entity, indexes=log.timestamps(env_ns, self.timebase.start_ns),
                                  columns=rr.Scalars.columns(scalars=log.to_db(
                                      result.envelope.astype(np.float64))))
            self._db_envelopes[smoothing] = db_entity
        for shown in (self._envelopes, self._db_envelopes):
            self.rec.log(shown[self._visible_envelope], rr.SeriesLines(visible_series=[False]),
                         static=True)
            self.rec.log(shown[smoothing], rr.SeriesLines(visible_series=[True]), static=True)
        self._visible_envelope = smoothing

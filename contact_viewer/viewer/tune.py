"""Live threshold tuning and interval editing of one bag: the session behind ``contact-viewer tune``.

:class:`TuneSession` reads the bag once (``log_bag`` logs every stream into the recording),
keeps the signal, the analysis and the label file in memory, and turns commands (``set``,
``step``, ``preset``, edits at the viewer's time cursor, ``undo``, ``redo``, ``goto``) into
a new label document, saved atomically at once, and a re-log of what changed: the threshold
lines, the interval lane, and the previous run's thresholds and intervals beside them.
No terminal I/O here (``contact_viewer.cli.tune_ui`` is the front end).

Re-logging into a live recording. Rerun cannot delete data, and checked in the headless
viewer (rerun-sdk 0.41), neither ``log.log_envelope`` nor ``log.log_segments`` can *replace*
what is shown:

* A time series draws the average of the values logged at the same time, so re-sending a
  threshold line at the same two times shows the mean of every run's threshold. Here each
  run ("generation" g) logs its line at ``t0 + 2g ns`` and ``end - 2g ns`` with a clear (a
  break in the line) 1 ns outside each end, and the threshold entities draw with
  aggregation off: only the current line is drawn (the offsets are nanoseconds).
* A state lane keeps every state change ever logged (a ``Clear`` does not hide later
  changes). Here each re-log also logs, at every time an earlier run put a change, the state
  the new intervals have there; at equal times the later row wins, so the lane shows exactly
  the new intervals (old boundaries can remain as same-state block edges).
* E(t) changes only with ``smoothing_s``; each smoothing gets its own entity
  (``/audio/envelope/E_<us>us``), logged once, and only the current one is visible.

All times in this module are seconds from the bag's first message unless a name says ``_ns``.
"""

from __future__ import annotations

import bisect
import contextlib
import dataclasses
import math
import shlex
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import rerun as rr

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.bag.open import check_path
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.errors import ContactViewerError, ParameterError, StreamError
from contact_viewer.labels.edits import EditSession, index_at
from contact_viewer.labels.schema import LabelFile, utc_now
from contact_viewer.labels.store import save_labels
from contact_viewer.segments.params import PRESETS, SegmentationParams, preset
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio
from contact_viewer.session.label_file import (
    StoredLabels,
    current_user,
    labels_from_analysis,
    read_bag_labels,
    reading_of,
)
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer import log, paths
from contact_viewer.viewer.bag_view import ViewSettings, log_bag

#: Tunable parameters and the step of ``step PARAM +1|-1`` (in the parameter's unit).
STEPS: dict[str, float] = {
    "alpha_offset": 0.01,
    "beta_factor": 0.05,
    "delta_min_s": 0.05,
    "gamma_squeeze_s": 0.05,
    "smoothing_s": 0.005,
    "min_contrast": 0.5,
    "noise_k": 0.5,
    "noise_percentile": 1.0,
    "signal_percentile": 1.0,
}

#: Short names accepted for parameters (``set alpha 0.2``).
ALIASES: dict[str, str] = {
    "alpha": "alpha_offset",
    "beta": "beta_factor",
    "delta": "delta_min_s",
    "delta_min": "delta_min_s",
    "gamma": "gamma_squeeze_s",
    "gamma_squeeze": "gamma_squeeze_s",
    "smoothing": "smoothing_s",
    "contrast": "min_contrast",
    "noise": "noise_percentile",
    "signal": "signal_percentile",
}

#: Cursor edits: command -> (EditSession op, what it does).
EDIT_COMMANDS: dict[str, tuple[str, str]] = {
    "split": ("split", "split the interval at the cursor in two"),
    "delete": ("delete", "delete the interval at the cursor"),
    "merge": ("merge_next", "merge the interval at the cursor with the next one"),
    "start": ("set_start", "move a start to the cursor"),
    "end": ("set_end", "move an end to the cursor"),
    "relabel": ("relabel", "relabel LABEL: give the interval at the cursor a class"),
    "flip": ("flip_contact", "flip the interval at the cursor contact <-> non-contact"),
}

HELP = """commands (times in seconds from the bag's first message):
  set PARAM VALUE     set a parameter (alpha_offset, beta_factor, delta_min_s, gamma_squeeze_s,
                      smoothing_s, min_contrast, noise_k, noise_percentile, signal_percentile;
                      short names alpha, beta, delta_min, gamma, smoothing work too)
  step PARAM +1|-1    change a parameter by one step (alpha 0.01, beta 0.05, delta_min 0.05 s,
                      gamma 0.05 s, smoothing 0.005 s)
  preset NAME         load a parameter preset (paper, tree_classifier)
  goto T              move the time cursor to T seconds
  split | delete | merge | start | end | relabel LABEL | flip
                      edit the interval at the time cursor (merge: with the next one;
                      start/end: move its start/end to the cursor)
  undo | redo         undo or redo the last change (parameters or edits)
  intervals           list the intervals;  status: parameters and cursor;  params
  save                save the label file (every change is already saved at once)
  quit                leave (the label file is saved)"""

#: Parameter-change latencies kept for ``TuneSession.latencies_ms`` (most recent).
_MAX_LATENCIES = 10_000
_RESULT_CACHE = 64


@dataclass(frozen=True)
class Outcome:
    """What one command did.

    Attributes:
        ok: False when the command was refused (the message says why); the session goes on.
        message: one or more lines for the user.
        changed: the label document changed (and was saved).
        quit: the user asked to leave.
        latency_ms: for parameter changes, milliseconds from the command to the intervals
            and thresholds re-logged and flushed to the viewer (the save not included).
        save_ms: milliseconds the atomic save of the label file took, when it ran.
    """

    ok: bool
    message: str
    changed: bool = False
    quit: bool = False
    latency_ms: float | None = None
    save_ms: float | None = None


def resolve_param(name: str) -> str:
    """The full name of a tunable parameter from its name, short name or name without ``_s``.

    Raises:
        ParameterError: not a tunable parameter (the message lists them).
    """
    key = name.strip().lower().replace("-", "_")
    key = ALIASES.get(key, key)
    if key not in STEPS and key + "_s" in STEPS:
        key += "_s"
    if key not in STEPS:
        raise ParameterError(f"unknown or non-tunable parameter {name!r}; tunable: "
                             f"{', '.join(STEPS)}")
    return key


def params_from_dict(values: dict[str, Any], fallback: SegmentationParams) -> SegmentationParams:
    """Parameters from a label file's ``params`` (unknown keys ignored); ``fallback`` fills gaps.

    Raises:
        ParameterError: a value is out of range.
    """
    known = {f.name for f in dataclasses.fields(SegmentationParams)}
    return fallback.replace(**{k: v for k, v in values.items() if k in known})


def preset_name(params: SegmentationParams) -> str | None:
    """The preset ``params`` equal, or None for hand-tuned parameters."""
    return next((name for name, p in PRESETS.items() if p == params), None)


def _params_key(params: SegmentationParams) -> tuple[float | int, ...]:
    return tuple(params.to_dict().values())


# -- re-logging helpers (see the module docstring) ------------------------------------------


def envelope_entity(smoothing_s: float) -> str:
    """Entity of E(t) for one smoothing window (seconds): ``/audio/envelope/E_<us>us``."""
    return f"{paths.AUDIO_ENVELOPE}_{round(smoothing_s * 1e6)}us"


class LaneLogger:
    """Re-logs one state lane so that it shows exactly the latest intervals.

    Args:
        rec: the recording.
        entity: the lane's entity path.
        start_ns: bag time of the bag's first message (interval times are relative to it).
        logged_ns: times where a state change was already logged on ``entity``.
    """

    def __init__(self, rec: rr.RecordingStream, entity: str, start_ns: int,
                 logged_ns: Sequence[int] = ()) -> None:
        self.rec = rec
        self.entity = entity
        self.start_ns = start_ns
        self._logged: set[int] = set(logged_ns)

    def log(self, segments: Sequence[Segment]) -> None:
        """Show ``segments`` (seconds from the bag's first message) on the lane."""
        times, states = log.state_changes(segments, self.start_ns)
        ordered = sorted(segments, key=lambda s: s.start_s)
        starts = [self.start_ns + round(s.start_s * NS_PER_S) for s in ordered]
        ends = [self.start_ns + round(s.end_s * NS_PER_S) for s in ordered]
        own = set(times)
        rows = dict(zip(times, states, strict=True))
        for t in self._logged - own:
            # The state the new intervals have at t overrides what an earlier run put there.
            i = bisect.bisect_right(starts, t) - 1
            rows[t] = ordered[i].label if i >= 0 and t < ends[i] else ""
        if not rows:
            return
        ts = sorted(rows)
        self.rec.send_columns(self.entity, indexes=[log.timestamps(ts)],
                              columns=rr.StateChange.columns(state=[rows[t] for t in ts]))
        self._logged.update(ts)


class LineLogger:
    """Re-logs a horizontal line (a threshold) over ``[t0_ns, end_ns]`` so only the last shows.

    Generation g is logged at ``t0_ns + 2g`` and ``end_ns - 2g`` nanoseconds, with a clear
    (a break in the line) 1 ns outside each end, so no earlier generation connects to it; the
    entity draws with aggregation off (the viewer would otherwise average the points of
    different generations that share a pixel column).
    """

    def __init__(self, rec: rr.RecordingStream, entity: str) -> None:
        self.rec = rec
        self.entity = entity
        self._gen = 0  # generation 0: what log_bag's log_envelope logged, if anything
        rec.log(entity, rr.SeriesLines(aggregation_policy="Off"), static=True)

    def log(self, value: float, t0_ns: int, end_ns: int) -> None:
        """Show the line at ``value`` from ``t0_ns`` to ``end_ns`` (bag time, ns)."""
        self._gen += 1
        offset = 2 * self._gen
        if end_ns - t0_ns <= 2 * offset + 2:  # a span too short for the offsets
            offset = 0
        times = [t0_ns + offset, end_ns - offset]
        breaks = [t0_ns + offset - 1, end_ns - offset + 1]
        self.rec.send_columns(self.entity, indexes=[log.timestamps(breaks)],
                              columns=rr.Clear.columns(is_recursive=[False, False]))
        self.rec.send_columns(self.entity, indexes=[log.timestamps(times)],
                              columns=rr.Scalars.columns(scalars=[value, value]))


# -- the viewer's time cursor ---------------------------------------------------------------


class ViewerCursor:
    """The viewer's time cursor on ``bag_time`` for one recording, via a ``ViewerClient``.

    Args:
        client: a connected ``rerun.experimental.ViewerClient``.
        recording_id: the recording's id (``rec.get_recording_id()``).
        start_ns: bag time of the bag's first message; cursor times are seconds from it.
    """

    def __init__(self, client: Any, recording_id: str, start_ns: int) -> None:
        self.client = client
        self.recording_id = recording_id
        self.start_ns = start_ns
        self.store_id: str | None = None
        self.last_error: str | None = None

    def _recording(self) -> Any | None:
        try:
            state = self.client.get_state()
        except Exception as err:  # the viewer was closed, or does not answer
            self.last_error = f"viewer not reachable: {err}"
            return None
        self.last_error = None
        for rec in state.recordings:
            if rec.store_id == self.store_id or str(rec.store_id).endswith(
                    f":{self.recording_id}"):
                self.store_id = rec.store_id
                return rec
        return None

    def wait_for_recording(self, timeout_s: float = 10.0) -> bool:
        """Wait until the viewer lists the recording; False after ``timeout_s`` seconds."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self._recording() is not None:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)

    def time_s(self) -> float | None:
        """The cursor in seconds from the bag's first message, or None (no viewer, other
        timeline, no cursor yet)."""
        rec = self._recording()
        if rec is None or rec.current_timeline != paths.TIMELINE or rec.current_time is None:
            return None
        return (int(rec.current_time) - self.start_ns) / NS_PER_S

    def seek(self, t_s: float, *, timeout_s: float = 2.0) -> bool:
        """Pause the cursor at ``t_s`` seconds; True once the viewer reports it there."""
        target = self.start_ns + round(t_s * NS_PER_S)
        try:
            self.client.set_time(paths.TIMELINE, timestamp=np.datetime64(target, "ns"),
                                 play_state="paused", recording=self.store_id)
        except Exception as err:
            self.last_error = f"viewer not reachable: {err}"
            return False
        deadline = time.monotonic() + timeout_s
        while True:
            rec = self._recording()
            if rec is not None and rec.current_time == target:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)


# -- the session ------------------------------------------------------------------------------


@dataclass
class _Shown:
    """What the viewer shows now: the document's intervals and the segmentation of its params."""

    segments: tuple[Segment, ...]
    result: SegmentationResult


@dataclass
class TuneStats:
    """Timings of the session, milliseconds."""

    latencies_ms: list[float] = field(default_factory=list)
    save_ms: list[float] = field(default_factory=list)


class TuneSession:
    """Threshold tuning and interval editing of one bag, every change saved at once.

    Args:
        bag: the bag (ROS 1 file, ROS 2 folder, .mcap, .db3).
        rec: the recording to log into (its sinks already set).
        settings: how to read and analyse the bag. Parameters and class come from the label
            file when there is one.
        labels_dir: folder of label files (None: beside the bag, see ``find_label_file``).
        user: name recorded with each edit (default: the login name).
        client: a connected ``rerun.experimental.ViewerClient`` showing ``rec``, for the time
            cursor; None (``--save`` mode, no viewer) uses the last ``goto``.
        on_roles: told the chosen topics before the bag is read (the CLI sends its layout).
        clock: ISO-8601 UTC time of each edit (tests pass a fixed one).

    Raises:
        LabelFileError: the label file is corrupt, from a newer schema or of another bag
            (it is never overwritten).
        BagError, StreamError: the bag cannot be read, or it has no audio to tune.
    """

    def __init__(self, bag: Path, rec: rr.RecordingStream, *, settings: ViewSettings | None = None,
                 labels_dir: Path | None = None, user: str | None = None, client: Any = None,
                 on_roles: Callable[[StreamRoles], None] | None = None,
                 clock: Callable[[], str] = utc_now) -> None:
        self.bag = Path(bag)
        self.rec = rec
        self.notes: list[str] = []
        self.stats = TuneStats()
        settings = settings or ViewSettings()
        check_path(self.bag)
        self.fingerprint = fingerprint(self.bag)
        # The label file first: a corrupt or foreign one fails before the bag is read.
        self.label_path, doc = read_bag_labels(self.bag, self.fingerprint, labels_dir)
        analysis_settings = settings.analysis
        if doc is not None:
            try:
                params = params_from_dict(dict(doc.params), analysis_settings.params)
            except ParameterError as err:
                params = analysis_settings.params
                self.notes.append(f"{self.label_path}: its parameters are unusable ({err}); "
                                  "starting from the command line's")
            analysis_settings = dataclasses.replace(analysis_settings, params=params,
                                                    preset=doc.preset, label=doc.label)
        # log_bag checks the file against this reading of the audio (recomputing its
        # automatic intervals when it was made from another one).
        view = log_bag(self.bag, rec, dataclasses.replace(
            settings, analysis=analysis_settings,
            labels=StoredLabels(self.label_path, doc, saves=True) if doc is not None else None),
            on_roles=on_roles)
        audio = view.data.audio
        if audio is None or view.analysis.segmentation is None:
            raise StreamError("the bag has no audio: there is nothing to tune", path=self.bag)
        self.view = view
        self.sample_rate = float(audio.sample_rate)
        self.start_ns = view.data.start_ns
        self.audio_t0_ns = audio.t0_ns
        self.audio_offset_s = view.data.audio_offset_s
        self.duration_s = view.data.duration_s
        self.signal: npt.NDArray[np.float32] = view.analysis.analysed
        self.reading = reading_of(view.data, analysis_settings)
        if view.labels is not None:
            self.notes += view.labels.warnings
            doc = view.labels.doc
            if view.labels.recomputed:
                save_labels(self.label_path, doc)  # the file holds what is shown
        # What log_bag put on the lane (a new document rounds times to the microsecond).
        logged = doc.segments if doc is not None else view.analysis.segments
        if doc is None:
            doc = labels_from_analysis(self.bag, self.fingerprint, view.analysis,
                                       analysis_settings, view.data)
            save_labels(self.label_path, doc)
            self.notes.append(f"created {self.label_path} from the automatic intervals")
        else:
            n_manual = sum(s.source == "manual" for s in doc.segments)
            self.notes.append(f"labels from {self.label_path}: {len(doc.segments)} intervals, "
                              f"{n_manual} manual, {len(doc.history)} edits in its history")
        self._label = doc.label
        self._base_params = analysis_settings.params
        self.edits = EditSession(doc, user or current_user(), clock=clock)
        self._results: OrderedDict[tuple[float | int, ...], SegmentationResult] = OrderedDict()
        self._results[_params_key(analysis_settings.params)] = view.analysis.segmentation
        self._lanes = {
            paths.SEGMENTS_AUTO: LaneLogger(rec, paths.SEGMENTS_AUTO, self.start_ns,
                                            log.state_changes(logged, self.start_ns)[0]),
            paths.SEGMENTS_PREVIOUS: LaneLogger(rec, paths.SEGMENTS_PREVIOUS, self.start_ns),
        }
        self._lines = {
            name: LineLogger(rec, name)
            for name in (paths.AUDIO_T_CONTACT, paths.AUDIO_T_NON_CONTACT,
                         paths.AUDIO_PREVIOUS_T_CONTACT, paths.AUDIO_PREVIOUS_T_NON_CONTACT)
        }
        # E(t) entity per smoothing window; log_bag logged the first one on AUDIO_ENVELOPE.
        self._envelopes: dict[float, str] = {analysis_settings.params.smoothing_s:
                                             paths.AUDIO_ENVELOPE}
        self._visible_envelope = analysis_settings.params.smoothing_s
        self._shown = _Shown(doc.segments, self._result(self.params))
        if self._shown.result is not view.analysis.segmentation:
            self._show(None)  # the file's parameters differ from what log_bag showed
        self._goto_s = 0.0
        self.cursor: ViewerCursor | None = None
        rec.flush()
        if client is not None:
            self.cursor = ViewerCursor(client, rec.get_recording_id() or "", self.start_ns)
            if self.cursor.wait_for_recording():
                self.cursor.seek(0.0)
            else:
                self.notes.append("the viewer does not list the recording yet; the time cursor "
                                  "falls back to the last goto")

    # -- state ----------------------------------------------------------------------------

    @property
    def doc(self) -> LabelFile:
        """The current label document (as saved)."""
        return self.edits.doc

    @property
    def params(self) -> SegmentationParams:
        """The parameters of the current document."""
        return params_from_dict(dict(self.doc.params), self._base_params)

    @property
    def result(self) -> SegmentationResult:
        """The segmentation of the current parameters (times from the audio's first sample)."""
        return self._result(self.params)

    def cursor_s(self) -> float:
        """The time cursor, seconds from the bag's first message: the viewer's when it shows
        this recording on ``bag_time``, else the last ``goto`` (0 at the start)."""
        if self.cursor is not None:
            t = self.cursor.time_s()
            if t is not None:
                return t
        return self._goto_s

    def interval_at(self, t_s: float) -> Segment | None:
        """The interval at ``t_s`` seconds (see ``labels.edits.index_at``), or None."""
        i = index_at(self.doc.segments, t_s)
        return self.doc.segments[i] if i is not None else None

    def status_line(self, t_s: float | None = None) -> str:
        """One line: parameters, cursor, interval under it, counts."""
        p = self.params
        t = self.cursor_s() if t_s is None else t_s
        seg = self.interval_at(t)
        here = (f"{seg.label} [{seg.start_s:.3f}, {seg.end_s:.3f}] s {seg.source}"
                if seg is not None else "no interval")
        n_contact = sum(s.contact for s in self.doc.segments)
        return (f"alpha={p.alpha_offset:g} beta={p.beta_factor:g} delta_min={p.delta_min_s:g}s "
                f"gamma={p.gamma_squeeze_s:g}s smoothing={p.smoothing_s:g}s | t={t:.3f}s: "
                f"{here} | {len(self.doc.segments)} intervals ({n_contact} contact)")

    def describe_intervals(self) -> str:
        """The intervals, one a line."""
        if not self.doc.segments:
            return "no intervals"
        return "\n".join(
            f"{i:3d}  [{s.start_s:8.3f}, {s.end_s:8.3f}] s  "
            f"{'contact' if s.contact else 'non-contact':11s}  {s.label:8s}  {s.source}"
            for i, s in enumerate(self.doc.segments))

    # -- commands -----------------------------------------------------------------------------

    def execute(self, line: str) -> Outcome:
        """Run one command line (see ``HELP``). User errors come back as ``ok=False``."""
        try:
            words = shlex.split(line, comments=True)
        except ValueError as err:
            return Outcome(False, f"cannot parse {line!r}: {err}")
        if not words:
            return Outcome(True, "")
        cmd, args = words[0].lower(), words[1:]
        try:
            return self._dispatch(cmd, args)
        except ParameterError as err:
            return Outcome(False, err.message)
        except ContactViewerError as err:  # e.g. the label file could not be written
            return Outcome(False, str(err))

    def _dispatch(self, cmd: str, args: list[str]) -> Outcome:
        def want(n: int, usage: str) -> None:
            if len(args) != n:
                raise ParameterError(f"usage: {usage}")

        if cmd in ("quit", "exit", "q"):
            return Outcome(True, f"labels saved in {self.label_path}", quit=True)
        if cmd in ("help", "?", "h"):
            return Outcome(True, HELP)
        if cmd == "set":
            want(2, "set PARAM VALUE")
            return self.set_param(args[0], _number(args[1]))
        if cmd == "step":
            want(2, "step PARAM +1|-1")
            return self.step_param(args[0], _direction(args[1]))
        if cmd == "preset":
            want(1, "preset NAME")
            return self.apply_preset(args[0])
        if cmd == "goto":
            want(1, "goto T (seconds from the bag's first message)")
            return self.goto(_number(args[0]))
        if cmd in EDIT_COMMANDS:
            if cmd == "relabel":
                want(1, "relabel LABEL")
                return self.edit(cmd, label=args[0])
            want(0, cmd)
            return self.edit(cmd)
        if cmd == "undo":
            want(0, "undo")
            return self.undo()
        if cmd == "redo":
            want(0, "redo")
            return self.redo()
        if cmd == "save":
            want(0, "save")
            return self.save()
        if cmd == "status":
            return Outcome(True, self.status_line())
        if cmd == "params":
            return Outcome(True, ", ".join(f"{k}={v:g}" for k, v in self.params.to_dict().items()))
        if cmd in ("intervals", "list", "ls"):
            return Outcome(True, self.describe_intervals())
        raise ParameterError(f"unknown command {cmd!r}; type help")

    def set_param(self, name: str, value: float) -> Outcome:
        """Set one parameter and re-segment (manual intervals are kept)."""
        key = resolve_param(name)
        return self.set_params({key: value})

    def set_params(self, changes: dict[str, float]) -> Outcome:
        """Set several parameters at once (one undoable change)."""
        started = time.perf_counter()
        changes = {resolve_param(k): v for k, v in changes.items()}
        new = self.params.replace(**changes)  # ParameterError names the allowed range
        what = ", ".join(f"{k} = {getattr(new, k):g}" for k in changes)
        return self._change_params(new, preset_name(new), what, started)

    def step_param(self, name: str, direction: int) -> Outcome:
        """Change a parameter by ``direction`` steps (see ``STEPS``)."""
        started = time.perf_counter()
        key = resolve_param(name)
        value = round(float(getattr(self.params, key)) + direction * STEPS[key], 9)
        new = self.params.replace(**{key: value})
        return self._change_params(new, preset_name(new), f"{key} = {value:g}", started)

    def apply_preset(self, name: str) -> Outcome:
        """Load a preset's parameters."""
        started = time.perf_counter()
        return self._change_params(preset(name), name, f"preset {name}", started)

    def _change_params(self, new: SegmentationParams, preset_label: str | None, what: str,
                       started: float) -> Outcome:
        if new == self.params:
            raise ParameterError(f"{what}: the parameters are unchanged")
        result = self._result(new)
        auto = tuple(s.shifted(self.audio_offset_s) for s in result.segments)
        before = self._shown
        self.edits.replace_auto(auto, new, preset_label, reading=self.reading)
        self._show(before)
        latency = (time.perf_counter() - started) * 1e3
        save_ms = self._save()
        self._record_latency(latency)
        n_contact = sum(s.contact for s in self.doc.segments)
        warn = "".join(f"\n  note: {w}" for w in result.warnings)
        return Outcome(True, f"{what}: {len(self.doc.segments)} intervals ({n_contact} contact), "
                             f"T_contact={result.t_contact:.4g}, "
                             f"T_non-contact={result.t_non_contact:.4g} "
                             f"[re-logged in {latency:.1f} ms]{warn}",
                       changed=True, latency_ms=latency, save_ms=save_ms)

    def edit(self, command: str, **args: Any) -> Outcome:
        """Apply a cursor edit (a key of ``EDIT_COMMANDS``) at the current cursor."""
        op, _ = EDIT_COMMANDS[command]
        t = self.cursor_s()
        before = self._shown
        old = self.doc.segments
        if op == "relabel":
            self.edits.apply(op, t=t, label=args["label"])
        else:
            self.edits.apply(op, t=t)
        self._show(before)
        save_ms = self._save()
        seg = self.interval_at(t)
        now = (f"; at the cursor: {seg.label} [{seg.start_s:.3f}, {seg.end_s:.3f}] s"
               if seg is not None else "; no interval at the cursor")
        return Outcome(True, f"{command} at {t:.3f} s: {len(old)} -> {len(self.doc.segments)} "
                             f"intervals{now}", changed=True, save_ms=save_ms)

    def undo(self) -> Outcome:
        """Undo the last change (parameters or edit); the file is saved at once."""
        return self._history_move(self.edits.undo, "undid")

    def redo(self) -> Outcome:
        """Redo the last undone change; the file is saved at once."""
        return self._history_move(self.edits.redo, "redid")

    def _history_move(self, move: Callable[[], LabelFile], verb: str) -> Outcome:
        before = self._shown
        last = self.doc.history[-1].op if self.doc.history else None
        move()
        op = last if verb == "undid" else (self.doc.history[-1].op if self.doc.history else "?")
        self._show(before)
        save_ms = self._save()
        return Outcome(True, f"{verb} {op}: {len(self.doc.segments)} intervals", changed=True,
                       save_ms=save_ms)

    def goto(self, t_s: float) -> Outcome:
        """Move the time cursor to ``t_s`` seconds from the bag's first message."""
        if not (math.isfinite(t_s) and 0.0 <= t_s <= self.duration_s):
            raise ParameterError(f"goto {t_s:g}: must be in [0, {self.duration_s:.3f}] seconds")
        self._goto_s = float(t_s)
        where = "no viewer"
        if self.cursor is not None:
            where = "viewer" if self.cursor.seek(t_s) else (
                f"viewer did not follow: {self.cursor.last_error or 'timeout'}")
        return Outcome(True, f"cursor at {t_s:.3f} s ({where}); {self.status_line(t_s)}")

    def save(self) -> Outcome:
        """Save the label file now."""
        ms = self._save()
        return Outcome(True, f"saved {self.label_path} ({ms:.1f} ms)", save_ms=ms)

    def close(self) -> None:
        """Flush the recording (the label file is saved after every change already)."""
        with contextlib.suppress(Exception):
            self.rec.flush(timeout_sec=5.0)

    # -- internals ------------------------------------------------------------------------

    def _result(self, params: SegmentationParams) -> SegmentationResult:
        key = _params_key(params)
        cached = self._results.get(key)
        if cached is not None:
            self._results.move_to_end(key)
            return cached
        result = segment_audio(self.signal, self.sample_rate, params=params,
                               label=self._label)
        self._results[key] = result
        while len(self._results) > _RESULT_CACHE:
            self._results.popitem(last=False)
        return result

    def _show(self, before: _Shown | None) -> None:
        """Re-log thresholds, E(t) (when smoothing changed) and the lanes; flush."""
        result = self.result
        now = _Shown(self.doc.segments, result)
        end_ns = self.audio_t0_ns + (int(result.envelope_times_s[-1] * NS_PER_S)
                                     if result.envelope.size else 0)
        self._lines[paths.AUDIO_T_CONTACT].log(result.t_contact, self.audio_t0_ns, end_ns)
        self._lines[paths.AUDIO_T_NON_CONTACT].log(result.t_non_contact, self.audio_t0_ns, end_ns)
        self._show_envelope(result)
        self._lanes[paths.SEGMENTS_AUTO].log(now.segments)
        if before is not None:
            prev = before.result
            self._lines[paths.AUDIO_PREVIOUS_T_CONTACT].log(prev.t_contact, self.audio_t0_ns,
                                                            end_ns)
            self._lines[paths.AUDIO_PREVIOUS_T_NON_CONTACT].log(prev.t_non_contact,
                                                                self.audio_t0_ns, end_ns)
            self._lanes[paths.SEGMENTS_PREVIOUS].log(before.segments)
        self._shown = now
        self.rec.flush()

    def _show_envelope(self, result: SegmentationResult) -> None:
        smoothing = result.params.smoothing_s
        if smoothing == self._visible_envelope:
            return
        entity = self._envelopes.get(smoothing)
        if entity is None:
            entity = envelope_entity(smoothing)
            self.rec.log(entity, rr.SeriesLines(names=f"E(t), smoothing {smoothing * 1e3:g} ms",
                                                colors=(255, 255, 255), widths=1.5), static=True)
            env_ns = self.audio_t0_ns + (result.envelope_times_s * NS_PER_S).astype(np.int64)
            self.rec.send_columns(entity, indexes=[log.timestamps(env_ns)],
                                  columns=rr.Scalars.columns(
                                      scalars=result.envelope.astype(np.float64)))
            self._envelopes[smoothing] = entity
        self.rec.log(self._envelopes[self._visible_envelope],
                     rr.SeriesLines(visible_series=[False]), static=True)
        self.rec.log(entity, rr.SeriesLines(visible_series=[True]), static=True)
        self._visible_envelope = smoothing

    def _save(self) -> float:
        started = time.perf_counter()
        save_labels(self.label_path, self.doc)
        self.edits.mark_saved()
        ms = (time.perf_counter() - started) * 1e3
        self.stats.save_ms.append(ms)
        del self.stats.save_ms[:-_MAX_LATENCIES]
        return ms

    def _record_latency(self, ms: float) -> None:
        self.stats.latencies_ms.append(ms)
        del self.stats.latencies_ms[:-_MAX_LATENCIES]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{text!r} must be a finite number")
    return value


def _direction(text: str) -> int:
    aliases = {"+": 1, "-": -1, "up": 1, "down": -1}
    if text in aliases:
        return aliases[text]
    try:
        value = int(text)
    except ValueError:
        raise ParameterError(f"step takes +1 or -1 (or +N / -N), found {text!r}") from None
    if value == 0:
        raise ParameterError("step 0 changes nothing: use +1 or -1")
    return value

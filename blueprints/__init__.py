"""The viewer layouts: the one home of every blueprint.

``build(name, cameras=...)`` gives a ``rerun.blueprint.Blueprint`` for the CLI
(``contact-viewer BAG --blueprint NAME``); ``python -m blueprints`` saves each layout as
``blueprints/NAME.rbl`` for a plain ``rerun recording.rrd blueprints/NAME.rbl``.
Entity paths come from ``blueprints.paths``.

``build(name, cameras, tune=TuneGenerations(current, previous))`` is the same layout for
``contact-viewer tune``, sent again after every change: the envelope view shows the current
generation's thresholds and the previous one's, dimmed and named ``(previous)``; the current
generation's lane is in the intervals view, the previous one's (dimmed) in a ``previous``
view below it; every other generation is left out of the views (the envelope view's contents
exclude ``generations/**`` and include back the two shown). The blueprint's size does not
grow with the history.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from blueprints import paths
from contact_viewer.segments.classes import CLASS_COLORS, CLASSES

if TYPE_CHECKING:
    import rerun.blueprint as rrb

DEFAULT_CAMERAS = (paths.camera("/camera1/color/image_raw"),)

#: The previous generation's threshold lines in ``tune``: (legend name, colour).
PREVIOUS_THRESHOLD_STYLE: dict[str, tuple[str, tuple[int, int, int]]] = {
    "T_contact": ("T_contact (previous)", (120, 40, 40)),
    "T_non_contact": ("T_non-contact (previous)", (40, 100, 120)),
}
#: The previous generation's lane: the class colours at this brightness.
PREVIOUS_LANE_DIM = 0.45
_UNKNOWN_COLOR = (158, 158, 158)


@dataclass(frozen=True)
class TuneGenerations:
    """Which generations of a ``tune`` session a layout shows.

    Attributes:
        current: shown as the thresholds and the interval lane.
        previous: shown dimmed beside them, named ``(previous)``; None before the first change.
        previous_thresholds: the previous generation's thresholds shown (those that moved;
            a stale one is left out of the view and its legend).
    """

    current: int
    previous: int | None = None
    previous_thresholds: tuple[str, ...] = paths.THRESHOLD_NAMES

    @property
    def shown(self) -> tuple[int, ...]:
        return (self.current,) if self.previous is None else (self.current, self.previous)


def _cursor_window(seconds: float) -> rrb.VisibleTimeRange:
    import rerun.blueprint as rrb

    return rrb.VisibleTimeRange(
        paths.SECONDS_TIMELINE,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=seconds),
    )


def _cameras(cameras: Sequence[str]) -> rrb.Container | rrb.View:
    import rerun.blueprint as rrb

    views = [rrb.Spatial2DView(origin=c, name=c.rsplit("/", 1)[-1]) for c in cameras]
    if len(views) == 1:
        return views[0]
    return rrb.Tabs(*views, name="cameras")


def _lanes(model: bool, tune: TuneGenerations | None = None) -> rrb.View | rrb.Container:
    """The interval lanes (truth, force check, prediction); with ``tune``, the current
    generation's lane in their view and the previous one's, dimmed, in a view below."""
    import rerun as rr
    import rerun.blueprint as rrb

    if tune is None:
        return rrb.StateTimelineView(origin=paths.SEGMENTS_ROOT, name="intervals",
                                     contents=_lane_entities(model, [paths.SEGMENTS_AUTO]))
    current = rrb.StateTimelineView(
        origin=paths.SEGMENTS_ROOT, name=f"intervals: generation {tune.current}",
        contents=_lane_entities(model, [paths.tune_lane(tune.current)]))
    overrides: dict[Any, Any] = {}  # (the viewer API keys by EntityPathLike)
    contents: list[str] = []
    name = "previous: none yet"
    if tune.previous is not None:
        lane = paths.tune_lane(tune.previous)
        states = [*CLASSES, "unknown"]
        overrides[lane] = rr.StateConfiguration(
            values=states, labels=[f"{s} (previous)" for s in states],
            colors=[_dim(CLASS_COLORS.get(s, _UNKNOWN_COLOR)) for s in states])
        contents = [lane]
        name = f"previous: generation {tune.previous}"
    previous = rrb.StateTimelineView(origin=paths.SEGMENTS_ROOT, name=name, contents=contents,
                                     overrides=overrides)
    return rrb.Vertical(current, previous, row_shares=[2, 1.2])


def _lane_entities(model: bool, intervals: list[str]) -> list[str]:
    return [*intervals, paths.SEGMENTS_FORCE, paths.SEGMENTS_DISAGREEMENT,
            *([paths.MODEL_PREDICTION] if model else [])]


def _dim(color: tuple[int, int, int]) -> tuple[int, int, int]:
    r, g, b = color
    return (round(r * PREVIOUS_LANE_DIM), round(g * PREVIOUS_LANE_DIM),
            round(b * PREVIOUS_LANE_DIM))


def _envelope(tune: TuneGenerations | None) -> rrb.View:
    """E(t) and the thresholds: log_bag's, or (tune) the current and previous generation's."""
    import rerun as rr
    import rerun.blueprint as rrb

    name = "envelope E(t) and thresholds"
    if tune is None:
        return rrb.TimeSeriesView(origin=paths.AUDIO_ENVELOPE_ROOT, name=name)
    contents = ["+ $origin/**", f"- {paths.AUDIO_T_CONTACT}", f"- {paths.AUDIO_T_NON_CONTACT}",
                f"- {paths.TUNE_THRESHOLDS_ROOT}/**", f"+ {paths.tune_generation(tune.current)}/**",
                *(f"+ {paths.tune_threshold(tune.previous, n)}" for n in tune.previous_thresholds
                  if tune.previous is not None)]
    overrides: dict[Any, Any] = {}  # (the viewer API keys by EntityPathLike)
    if tune.previous is not None:
        for threshold, (label, color) in PREVIOUS_THRESHOLD_STYLE.items():
            if threshold not in tune.previous_thresholds:
                continue
            overrides[paths.tune_threshold(tune.previous, threshold)] = rr.SeriesLines(
                names=label, colors=color, widths=1.0)
    return rrb.TimeSeriesView(origin=paths.AUDIO_ENVELOPE_ROOT, name=name, contents=contents,
                              overrides=overrides)


def default(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
            tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """Camera, waveform, envelope with thresholds, live mel, intervals, force, audio, logs."""
    import rerun.blueprint as rrb

    signals = rrb.Vertical(
        rrb.TimeSeriesView(origin=paths.AUDIO_WAVEFORM_ROOT, name="waveform (±2 s)",
                           time_ranges=_cursor_window(2.0)),
        _envelope(tune),
        rrb.Tabs(
            rrb.TimeSeriesView(origin=paths.FORCE_ROOT, name="force (N)",
                               contents=[paths.FORCE_XYZ, paths.FORCE_MAGNITUDE]),
            rrb.TimeSeriesView(origin=paths.TORQUE_XYZ, name="torque (N m)"),
        ),
        *( [rrb.TimeSeriesView(origin=paths.MODEL_ROOT, name="class probabilities and errors",
                               contents=[f"{paths.MODEL_PROBABILITIES}/**", paths.MODEL_ERRORS],
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.0)))] if model else []),
    )
    top = rrb.Horizontal(
        rrb.Vertical(_cameras(cameras),
                     rrb.Spatial2DView(origin=paths.MEL_LIVE, name="mel (cursor ±1 s)"),
                     row_shares=[3, 2]),
        signals,
        column_shares=[2, 3],
    )
    bottom = rrb.Horizontal(
        rrb.Spatial2DView(origin=paths.MEL_FULL, name="mel (whole bag)"),
        rrb.AudioView(origin=paths.AUDIO_CLIP, name="audio"),
        rrb.Tabs(
            rrb.TextLogView(origin=paths.EVENTS_ROOT, name="events"),
            rrb.TextDocumentView(origin=paths.INFO, name="info"),
        ),
        column_shares=[2, 2, 2],
    )
    return rrb.Blueprint(
        rrb.Vertical(top, _lanes(model, tune), bottom, row_shares=[5, 2.5, 2.5]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=paths.SECONDS_TIMELINE),
    )


def audio(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
          tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """For tuning thresholds: envelope and intervals large, camera small."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(_cameras(cameras),
                           rrb.Spatial2DView(origin=paths.MEL_FULL, name="mel (whole bag)"),
                           column_shares=[1, 3]),
            _envelope(tune),
            _lanes(model, tune),
            rrb.TimeSeriesView(origin=paths.AUDIO_WAVEFORM_ROOT, name="waveform"),
            row_shares=[2, 3, 1, 2] if tune is None else [2, 3, 3, 1.5],
        ),
        rrb.TimePanel(state="expanded", timeline=paths.SECONDS_TIMELINE),
        collapse_panels=True,
    )


def evaluation_summary() -> rrb.Blueprint:
    """``contact-viewer evaluate``'s summary recording: confusion pictures beside the report."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.Spatial2DView(origin=paths.SUMMARY_CONFUSION, name="confusion"),
                         rrb.Spatial2DView(origin=paths.SUMMARY_BINARY_CONFUSION,
                                           name="binary confusion")),
            rrb.TextDocumentView(origin=paths.SUMMARY_REPORT, name="report"),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


LAYOUTS: dict[str, Callable[..., rrb.Blueprint]] = {"default": default, "audio": audio}


def build(name: str, cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
          tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """The layout ``name`` for these camera entities (with ``tune``: showing those
    generations of a tune session). Raises KeyError for an unknown name."""
    return LAYOUTS[name](cameras, model=model, tune=tune)

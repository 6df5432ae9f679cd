"""The viewer layouts: the one home of every blueprint.

``build(name, cameras=...)`` gives a ``rerun.blueprint.Blueprint`` for the CLI
(``contact-viewer BAG --blueprint NAME``); ``python -m blueprints`` saves each layout as
``blueprints/NAME.rbl`` for a plain ``rerun recording.rrd blueprints/NAME.rbl``.
Entity paths come from ``contact_viewer.viewer.paths``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from contact_viewer.viewer import paths

if TYPE_CHECKING:
    import rerun.blueprint as rrb

DEFAULT_CAMERAS = (paths.camera("/camera1/color/image_raw"),)


def _cursor_window(seconds: float) -> rrb.VisibleTimeRange:
    import rerun.blueprint as rrb

    return rrb.VisibleTimeRange(
        paths.TIMELINE,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
        end=rrb.TimeRangeBoundary.cursor_relative(seconds=seconds),
    )


def _cameras(cameras: Sequence[str]) -> rrb.Container | rrb.View:
    import rerun.blueprint as rrb

    views = [rrb.Spatial2DView(origin=c, name=c.rsplit("/", 1)[-1]) for c in cameras]
    if len(views) == 1:
        return views[0]
    return rrb.Tabs(*views, name="cameras")


def _lanes(model: bool) -> rrb.View:
    import rerun.blueprint as rrb

    contents = [paths.SEGMENTS_AUTO, paths.SEGMENTS_PREVIOUS, paths.SEGMENTS_FORCE,
                paths.SEGMENTS_DISAGREEMENT]
    if model:
        contents.append(paths.MODEL_PREDICTION)
    return rrb.StateTimelineView(origin=paths.SEGMENTS_ROOT, contents=[f"{c}" for c in contents],
                                 name="intervals")


def default(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False) -> rrb.Blueprint:
    """Camera, waveform, envelope with thresholds, live mel, intervals, force, audio, logs."""
    import rerun.blueprint as rrb

    signals = rrb.Vertical(
        rrb.TimeSeriesView(origin=paths.AUDIO_WAVEFORM_ROOT, name="waveform (±2 s)",
                           time_ranges=_cursor_window(2.0)),
        rrb.TimeSeriesView(origin=paths.AUDIO_ENVELOPE_ROOT,
                           name="envelope E(t) and thresholds"),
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
        rrb.Vertical(top, _lanes(model), bottom, row_shares=[5, 2.5, 2.5]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


def audio(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False) -> rrb.Blueprint:
    """For tuning thresholds: envelope and intervals large, camera small."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(_cameras(cameras),
                           rrb.Spatial2DView(origin=paths.MEL_FULL, name="mel (whole bag)"),
                           column_shares=[1, 3]),
            rrb.TimeSeriesView(origin=paths.AUDIO_ENVELOPE_ROOT,
                           name="envelope E(t) and thresholds"),
            _lanes(model),
            rrb.TimeSeriesView(origin=paths.AUDIO_WAVEFORM_ROOT, name="waveform"),
            row_shares=[2, 3, 1, 2],
        ),
        rrb.TimePanel(state="expanded"),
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


def build(name: str, cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False
          ) -> rrb.Blueprint:
    """The layout ``name`` for these camera entities. Raises KeyError for an unknown name."""
    return LAYOUTS[name](cameras, model=model)

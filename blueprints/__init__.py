"""The viewer layouts: the one home of every blueprint.

``build(name, cameras=...)`` gives a ``rerun.blueprint.Blueprint`` for the CLI
(``contact-viewer BAG --blueprint NAME``); ``python -m blueprints`` saves each layout as
``blueprints/NAME.rbl`` for a plain ``rerun recording.rrd blueprints/NAME.rbl``.
Entity paths come from ``blueprints.paths``.

Every layout: the bag's name and info in a view of its own (never a hidden tab); everything
over the whole bag in ONE plot on the right, the aligned strip (``contact_viewer.viewer.strip``:
envelope and thresholds in dB, the lanes, |F| and the class probabilities on bands above 0 dB),
so one instant is one x (stacked plots size their y gutters apart, a lane view has none); the
detail views (envelope, force in N, torque, probabilities, lanes with their labels) in tabs
behind it; the whole-bag mel, an image whose x Rerun 0.41 does not map to the time axis
(letterboxed), in a tab of the left column; legends only where they cover no data (else the
title names the series' colours); the time panel on ``bag_seconds`` (seconds from the bag's
start).

``build(name, cameras, tune=TuneGenerations(current, previous))`` is the same layout for
``contact-viewer tune``, sent again after every change: the strip and the envelope views show
the current generation's thresholds and the previous one's, dimmed, dotted and named
``(previous)``; the current generation's lane is on the strip's truth row and in the intervals
view, the previous one's (dimmed) a row above it and in a ``previous`` view; the events list
shows the current generation's intervals; every other generation is left out of the views
(their contents exclude ``generations/**`` and include back the two shown). The blueprint's
size does not grow with the history.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from blueprints import paths
from contact_viewer.segments.classes import lane_states

if TYPE_CHECKING:
    import rerun.blueprint as rrb

DEFAULT_CAMERAS = (paths.camera("/camera1/color/image_raw"),)

#: The previous generation's threshold lines in ``tune``: (legend name, colour with alpha).
#: Dimmed (the current lines' colours at 45 % opacity) and drawn as dots, not lines.
PREVIOUS_THRESHOLD_STYLE: dict[str, tuple[str, tuple[int, int, int, int]]] = {
    "T_contact": ("T_contact (previous)", (229, 57, 53, 115)),
    "T_non_contact": ("T_non-contact (previous)", (0, 160, 180, 115)),
}
#: The previous generation's lane: the class colours at this opacity.
PREVIOUS_LANE_DIM = 0.45
#: The series of a plot without a legend are named in its title (a legend would cover data or,
#: in a short plot, be clipped).
_ENVELOPE_DB_NAME = "envelope (dB): E(t) purple, T_contact red, T_non-contact teal"
_ENVELOPE_NAME = "envelope (linear): E(t) purple, T_contact red, T_non-contact teal"
_WAVEFORM_NAME = "waveform{}: raw blue, denoised amber"
#: ``tune``'s envelope views: the legend covered the end of the plot, so the title names them.
_TUNE_ENVELOPE_DB_NAME = ("envelope (dB): E(t) purple, T_contact red, T_non-contact teal; "
                          "previous generation dotted")
_TUNE_ENVELOPE_NAME = ("envelope (linear): E(t) purple, T_contact red, T_non-contact teal; "
                       "previous generation dotted")
#: The whole-bag spectrogram is an image: Rerun 0.41 letterboxes it, so its x does not follow
#: the plots' time axis; it sits beside the stack (a tab in the left column), not under it.
_MEL_FULL_NAME = "mel (whole bag; line: time cursor)"
#: The top of the probabilities' axis: 0-1 and a margin.
_PROBABILITY_TOP = 1.08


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


def _legend(visible: bool = True) -> rrb.PlotLegend:
    """Legends in the top-right corner (the end of a bag is usually quiet: no contact), or
    none where the view's name says what its series are (a short plot clips its legend)."""
    import rerun.blueprint as rrb

    return rrb.PlotLegend(corner="RightTop", visible=visible)


def _series(**kwargs: Any) -> rrb.View:
    """A time series view over the whole bag, its time axis linked to every other one."""
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(axis_x=_whole_bag_axis(), **kwargs)


def _state_view(**kwargs: Any) -> rrb.View:
    """A lane view, its time axis linked like :func:`_series`'s."""
    import rerun.blueprint as rrb

    return rrb.StateTimelineView(time_view=_whole_bag_axis(), **kwargs)


def _whole_bag_axis() -> Any:
    """Linked time axes: zooming or panning one view over the whole bag moves them all."""
    import rerun.blueprint as rrb

    return rrb.TimeAxis(link="LinkToGlobal")


def _cameras(cameras: Sequence[str]) -> rrb.Container | rrb.View:
    import rerun.blueprint as rrb

    views = [rrb.Spatial2DView(origin=c, name=f"camera {c.rsplit('/', 1)[-1]}")
             for c in cameras]
    if len(views) == 1:
        return views[0]
    return rrb.Tabs(*views, name="cameras")


def _info() -> rrb.View:
    """The bag's name (the info document's title) and what was read: always on screen."""
    import rerun.blueprint as rrb

    return rrb.TextDocumentView(origin=paths.INFO, name="bag")


def _events(*extra: rrb.View, tune: TuneGenerations | None = None) -> rrb.Container:
    """The events (seconds from the bag's start in full) and the playable audio (and
    ``extra`` views, as tabs behind them). With ``tune``: the current generation's intervals,
    not the opening's."""
    import rerun.blueprint as rrb

    columns = rrb.TextLogColumns(
        timeline_columns=[rrb.encodings.TimelineColumn(paths.SECONDS_TIMELINE),
                          rrb.encodings.TimelineColumn(paths.TIMELINE, visible=False)],
        text_log_columns=[rrb.encodings.TextLogColumn("LogLevel"),
                          rrb.encodings.TextLogColumn("Body")])
    contents = ["$origin/**"] if tune is None else [
        "+ $origin/**", f"- {paths.SEGMENT_EVENTS}", f"- {paths.TUNE_EVENTS_ROOT}/**",
        f"+ {paths.tune_events(tune.current)}"]
    name = "events" if tune is None else f"events: generation {tune.current}"
    return rrb.Tabs(rrb.TextLogView(origin=paths.EVENTS_ROOT, name=name, columns=columns,
                                    contents=contents),
                    rrb.AudioView(origin=paths.AUDIO_CLIP, name="audio"), *extra)


def _lanes(model: bool, tune: TuneGenerations | None = None) -> list[rrb.View]:
    """The interval lanes (truth, prediction, errors, force check, force vs audio); with
    ``tune``, the current generation's lane in their view and the previous one's, dimmed,
    in a view of its own below."""
    import rerun as rr

    if tune is None:
        name = "lanes: truth, prediction, errors, force check" if model else (
            "lanes: intervals (truth), force check")
        return [_state_view(origin=paths.SEGMENTS_ROOT, name=name,
                            contents=_lane_entities(model, [paths.SEGMENTS_AUTO]))]
    current = _state_view(
        origin=paths.SEGMENTS_ROOT, name=f"intervals: generation {tune.current}",
        contents=_lane_entities(model, [paths.tune_lane(tune.current)]))
    overrides: dict[Any, Any] = {}  # (the viewer API keys by EntityPathLike)
    contents: list[str] = []
    name = "previous: none yet"
    if tune.previous is not None:
        lane = paths.tune_lane(tune.previous)
        values, labels, colors = lane_states()
        # (labels as in the lane above: the view's name says which generation this is, and a
        # " (previous)" suffix only cut the labels short)
        overrides[lane] = rr.StateConfiguration(values=values, labels=labels,
                                                colors=[_dim(c) for c in colors])
        contents = [lane]
        name = f"previous: generation {tune.previous}"
    previous = _state_view(origin=paths.SEGMENTS_ROOT, name=name, contents=contents,
                           overrides=overrides)
    return [current, previous]


def _lane_entities(model: bool, intervals: list[str]) -> list[str]:
    return [*intervals, paths.SEGMENTS_FORCE, paths.SEGMENTS_DISAGREEMENT,
            *([paths.MODEL_PREDICTION, paths.MODEL_ERROR_LANE] if model else [])]


def _dim(color: tuple[int, int, int]) -> tuple[int, int, int, int]:
    """A colour at :data:`PREVIOUS_LANE_DIM` opacity: dimmed on a dark and a light theme."""
    return (*color, round(255 * PREVIOUS_LANE_DIM))


def _tune_db_rules(tune: TuneGenerations) -> list[str]:
    """Content rules for tune's dB thresholds: log_bag's and every other generation's out,
    the current generation's and the previous one's moved thresholds in."""
    return [f"- {paths.AUDIO_T_CONTACT_DB}", f"- {paths.AUDIO_T_NON_CONTACT_DB}",
            f"- {paths.TUNE_THRESHOLDS_DB_ROOT}/**",
            f"+ {paths.tune_generation_db(tune.current)}/**",
            *(f"+ {paths.tune_threshold_db(tune.previous, n)}"
              for n in tune.previous_thresholds if tune.previous is not None)]


def _previous_db_overrides(tune: TuneGenerations) -> dict[Any, Any]:
    """The previous generation's moved dB thresholds drawn dimmed and dotted, named
    ``(previous)`` (the viewer API keys by EntityPathLike)."""
    import rerun as rr

    overrides: dict[Any, Any] = {}
    if tune.previous is not None:
        for threshold, (label, color) in PREVIOUS_THRESHOLD_STYLE.items():
            if threshold in tune.previous_thresholds:
                overrides[paths.tune_threshold_db(tune.previous, threshold)] = rr.SeriesPoints(
                    names=f"{label} (dB)", colors=color, marker_sizes=1.5)
    return overrides


def _tune_envelope_db(tune: TuneGenerations) -> rrb.View:
    """For ``tune``: E(t) and the current (and previous) generation's thresholds in dB."""
    return _series(origin=paths.AUDIO_ENVELOPE_DB_ROOT, name=_TUNE_ENVELOPE_DB_NAME,
                   contents=["+ $origin/**", *_tune_db_rules(tune)],
                   overrides=_previous_db_overrides(tune), plot_legend=_legend(False))


def _envelope(tune: TuneGenerations | None) -> rrb.View | rrb.Container:
    """E(t) and the thresholds in dB (log_bag's), or, for ``tune``, on the linear scale the
    generations are logged on: the current and the previous generation's."""
    import rerun as rr
    import rerun.blueprint as rrb

    if tune is None:
        return _series(origin=paths.AUDIO_ENVELOPE_DB_ROOT, name=_ENVELOPE_DB_NAME,
                       plot_legend=_legend(False))
    name = _TUNE_ENVELOPE_NAME
    contents = ["+ $origin/**", f"- {paths.AUDIO_T_CONTACT}", f"- {paths.AUDIO_T_NON_CONTACT}",
                f"- {paths.TUNE_THRESHOLDS_ROOT}/**", f"+ {paths.tune_generation(tune.current)}/**",
                *(f"+ {paths.tune_threshold(tune.previous, n)}" for n in tune.previous_thresholds
                  if tune.previous is not None)]
    overrides: dict[Any, Any] = {}  # (the viewer API keys by EntityPathLike)
    if tune.previous is not None:
        for threshold, (label, color) in PREVIOUS_THRESHOLD_STYLE.items():
            if threshold not in tune.previous_thresholds:
                continue
            overrides[paths.tune_threshold(tune.previous, threshold)] = rr.SeriesPoints(
                names=label, colors=color, marker_sizes=1.5)
    linear = _series(origin=paths.AUDIO_ENVELOPE_ROOT, name=name, contents=contents,
                     overrides=overrides, plot_legend=_legend(False))
    return rrb.Tabs(_tune_envelope_db(tune), linear)  # dB in front: both thresholds in view


def _force() -> rrb.Container:
    import rerun.blueprint as rrb

    return rrb.Tabs(
        _series(origin=paths.FORCE_ROOT, name="force (N): |F| orange, x y z",
                contents=[paths.FORCE_XYZ, paths.FORCE_MAGNITUDE],
                plot_legend=_legend(False)),
        _series(origin=paths.TORQUE_XYZ, name="torque (N m): x pink, y light green, z light blue",
                plot_legend=_legend(False)),
    )


def _probabilities() -> rrb.View:
    import rerun.blueprint as rrb

    return _series(origin=paths.MODEL_ROOT,
                   name="class probabilities (the lanes' colours), errors x",
                   contents=[f"{paths.MODEL_PROBABILITIES}/**", paths.MODEL_ERRORS],
                   axis_y=rrb.ScalarAxis(range=(-0.02, _PROBABILITY_TOP), zoom_lock=True),
                   plot_legend=_legend(False))


def _waveform(seconds: float | None) -> rrb.View:
    import rerun.blueprint as rrb

    if seconds is None:
        return _series(origin=paths.AUDIO_WAVEFORM_ROOT,
                       name=_WAVEFORM_NAME.format(""), plot_legend=_legend(False))
    return rrb.TimeSeriesView(origin=paths.AUDIO_WAVEFORM_ROOT,
                              name=_WAVEFORM_NAME.format(f" ±{seconds:g} s"),
                              time_ranges=_cursor_window(seconds), plot_legend=_legend(False))


def _mel(entity: str, name: str) -> rrb.View:
    import rerun.blueprint as rrb

    return rrb.Spatial2DView(origin=entity, name=name)


def _flat(item: rrb.View | rrb.Container) -> list[rrb.View]:
    """The views of ``item`` (a view, or the tabs of a container), to sit as tabs of their
    own behind the strip."""
    import rerun.blueprint as rrb

    if isinstance(item, rrb.View):
        return [item]
    return [view for child in item.contents for view in _flat(child)]


def _strip(model: bool, tune: TuneGenerations | None) -> rrb.View:
    """The aligned strip (``contact_viewer.viewer.strip``): E(t) and the thresholds in dB,
    and above 0 dB the lanes, |F| and (with a model) the probabilities, in one plot, so one
    instant is one x for all of them (stacked plots each size their own y gutter)."""
    if tune is None:
        contents = [f"+ {paths.AUDIO_ENVELOPE_DB_ROOT}/**", f"- {paths.TUNE_THRESHOLDS_DB_ROOT}/**",
                    f"+ {paths.STRIP_ROOT}/**", f"- {paths.STRIP_TUNE_LANES}/**"]
        overrides: dict[Any, Any] = {}
        lanes = ("truth, prediction, errors, force check, force vs audio" if model
                 else "truth, force check, force vs audio")
    else:
        contents = [f"+ {paths.AUDIO_ENVELOPE_DB_ROOT}/**", *_tune_db_rules(tune),
                    f"+ {paths.STRIP_ROOT}/**", f"- {paths.strip_lane(paths.SEGMENTS_AUTO)}",
                    f"- {paths.STRIP_TUNE_LANES}/**", f"+ {paths.strip_tune_lane(tune.current)}",
                    *([f"+ {paths.strip_tune_lane(tune.previous)}/previous"]
                      if tune.previous is not None else [])]
        overrides = _previous_db_overrides(tune)
        lanes = (f"generation {tune.current}, previous (dim), force check, force vs audio")
    name = (f"E(t) dB purple, T_contact red, T_non-contact teal; above 0 dB: {lanes}, |F| "
            f"orange{', P(class)' if model else ''} (hover: names)")
    return _series(origin="/", name=name, contents=contents, overrides=overrides,
                   plot_legend=_legend(False))


def _panels(expanded_time: bool) -> list[Any]:
    import rerun.blueprint as rrb

    return [rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(state="expanded" if expanded_time else "collapsed",
                          timeline=paths.SECONDS_TIMELINE)]


def default(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
            tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """Left: the bag's name and info, camera, live mel (the whole-bag mel in a tab behind it),
    waveform, events and audio. Right, over the whole bag: the aligned strip (envelope with
    thresholds, the lanes, |F|, the class probabilities in one plot), with the detail views
    (envelope, force in N, torque, probabilities, the lanes with their labels) in tabs
    behind it."""
    import rerun.blueprint as rrb

    details = [*_flat(_envelope(tune)), *_flat(_force()),
               *([_probabilities()] if model else []), *_lanes(model, tune)]
    mels = rrb.Tabs(_mel(paths.MEL_LIVE, "mel (cursor ±1 s, at the line)"),
                    _mel(paths.MEL_FULL, _MEL_FULL_NAME), name="mel")
    left = rrb.Vertical(_info(), _cameras(cameras), mels,
                        _waveform(2.0), _events(tune=tune), row_shares=[1.6, 3.2, 2.2, 1.8, 2.4])
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Tabs(_strip(model, tune), *details, name="whole bag"),
                       column_shares=[1.0, 2.4]),
        *_panels(expanded_time=False),
    )


def audio(cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
          tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """For tuning thresholds: the aligned strip large over the whole bag (envelope,
    thresholds, lanes; the dB and linear envelopes, probabilities, lanes with their labels
    and the whole-bag waveform in tabs behind it), camera small."""
    import rerun.blueprint as rrb

    details: list[rrb.View] = [*_flat(_envelope(tune))]
    if tune is None:
        details.append(_series(origin=paths.AUDIO_ENVELOPE_ROOT, name=_ENVELOPE_NAME,
                               plot_legend=_legend(False)))
    details += [*([_probabilities()] if model else []), *_lanes(model, tune), _waveform(None)]
    left = rrb.Vertical(_info(), _cameras(cameras),
                        _events(_mel(paths.MEL_FULL, _MEL_FULL_NAME), tune=tune),
                        row_shares=[1.5, 3.0, 2.5])
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Tabs(_strip(model, tune), *details, name="whole bag"),
                       column_shares=[1.0, 3.0]),
        *_panels(expanded_time=False),
    )


def evaluation_summary(map_bounds: tuple[float, float, float, float] | None = None
                       ) -> rrb.Blueprint:
    """``contact-viewer evaluate``'s summary recording: what to look at first (notes, trials
    ranked by errors, the most confident errors with their commands) at the top left, the map
    of the windows under it (showing ``map_bounds``, x0, x1, y0, y1, when given: the viewer's
    own fit cuts points off); the tables and the confusion pictures on the right."""
    import rerun.blueprint as rrb

    bounds = None if map_bounds is None else rrb.VisualBounds2D(
        x_range=map_bounds[:2], y_range=map_bounds[2:])

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(rrb.TextDocumentView(origin=paths.SUMMARY_REVIEW, name="review first"),
                         rrb.Spatial2DView(origin=paths.SUMMARY_MAP, visual_bounds=bounds,
                                           name="windows (PCA of the features; ring: error)"),
                         row_shares=[3, 2]),
            rrb.Vertical(rrb.TextDocumentView(origin=paths.SUMMARY_REPORT, name="tables"),
                         rrb.Horizontal(
                             rrb.Spatial2DView(origin=paths.SUMMARY_CONFUSION, name="confusion"),
                             rrb.Spatial2DView(origin=paths.SUMMARY_BINARY_CONFUSION,
                                               name="binary confusion")),
                         row_shares=[3, 2]),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


LAYOUTS: dict[str, Callable[..., rrb.Blueprint]] = {"default": default, "audio": audio}


def build(name: str, cameras: Sequence[str] = DEFAULT_CAMERAS, *, model: bool = False,
          tune: TuneGenerations | None = None) -> rrb.Blueprint:
    """The layout ``name`` for these camera entities (with ``tune``: showing those
    generations of a tune session). Raises KeyError for an unknown name."""
    return LAYOUTS[name](cameras, model=model, tune=tune)


def shows(layout: rrb.Blueprint, entity: str) -> bool:
    """Whether a view of ``layout`` may show ``entity`` (or an entity under it): a view's
    origin at or under it, or one of its contents' inclusions (``+ PATH``, ``PATH``,
    ``PATH/**``, ``$origin`` resolved) covering it or under it. Exclusions are not
    subtracted: a False is certain, a True may be too much."""
    return any(_covers(rule, entity)
               for view in views(layout.root_container) for rule in _inclusions(view))


def views(item: Any) -> Iterator[Any]:
    """Every view in a container (a layout's ``root_container``) or the view itself, in
    order, through nested containers and tabs."""
    import rerun.blueprint as rrb

    if isinstance(item, rrb.View):
        yield item
    else:
        for child in item.contents:
            yield from views(child)


def _inclusions(view: Any) -> Iterator[str]:
    origin = str(view.origin)
    contents = view.contents
    rules = [contents] if isinstance(contents, str) else list(contents or ["$origin/**"])
    yield origin
    for rule in map(str, rules):
        rule = rule.strip()
        if rule.startswith("-"):
            continue
        yield rule.removeprefix("+").strip().replace("$origin", origin.rstrip("/"))


def _covers(rule: str, entity: str) -> bool:
    """``rule`` (a path, or a path ending in ``/**``) names ``entity``, an entity under it,
    or one above it."""
    base = rule.removesuffix("/**").rstrip("/") or "/"
    if rule.endswith("/**") and (base == "/" or entity == base
                                 or entity.startswith(base + "/")):
        return True
    return entity == base or base.startswith(entity.rstrip("/") + "/")

"""The aligned strip: everything over the whole bag in ONE time-series view (issue 16).

Rerun 0.41 sizes each plot's y-axis gutter from its own tick labels, and a lane view
(``StateTimelineView``) has none, so views stacked in a column put one instant at different
x (rerun-io/rerun#11155). One plot has one gutter: the layouts draw the envelope, its
thresholds, |F|, the class probabilities and every interval lane in one
``TimeSeriesView`` (``blueprints``), each row on its own band of the y axis:

* E(t) and the thresholds in dB, as logged (``paths.AUDIO_ENVELOPE_DB`` ...): at most 0 dB;
* above 0 (where no level of normalised audio reaches), fixed rows (:data:`LANE_LEVELS`,
  :data:`FORCE_BAND`, :data:`PROBABILITY_BAND`): an interval lane is a thick line at its
  level while an interval lasts, in the class colour, a lighter shade every other interval
  (a split shows as two), thinner for a manual interval; |F| scaled to its band (its
  maximum at the band's top); probabilities 0-1 over their band.

The rows are fixed numbers (not fitted to a bag), so every logger places its row without
knowing the others; the detail views (force in N, the lanes with their labels) stay in tabs
behind the strip.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr

from blueprints import paths
from contact_viewer.segments.classes import MANUAL_SUFFIX, lane_states
from contact_viewer.viewer.timelines import timestamps

#: Height (strip units, the envelope's dB) of each lane's row; a lane is drawn at its level.
LANE_LEVELS: dict[str, float] = {
    paths.strip_lane(paths.SEGMENTS_AUTO): 6.0,
    "previous": 12.0,  # tune's previous generation
    paths.strip_lane(paths.SEGMENTS_FORCE): 18.0,
    paths.strip_lane(paths.SEGMENTS_DISAGREEMENT): 24.0,
    paths.strip_lane(paths.MODEL_PREDICTION): 60.0,
    paths.strip_lane(paths.MODEL_ERROR_LANE): 66.0,
}
#: (bottom, top) of |F|'s band: 0 N at the bottom, the bag's largest |F| at the top.
FORCE_BAND = (30.0, 54.0)
#: (bottom, top) of the class probabilities' band: 0 at the bottom, 1 at the top.
PROBABILITY_BAND = (72.0, 96.0)
#: Line widths of a lane (points): automatic and manual intervals.
LANE_WIDTH = 9.0
MANUAL_LANE_WIDTH = 4.0
#: How much of white the every-other-interval shade mixes in.
SHADE_MIX = 0.4


def shade(color: Sequence[int], mix: float = SHADE_MIX) -> tuple[int, ...]:
    """``color`` (RGB or RGBA) lightened towards white by ``mix`` (0-1); alpha kept."""
    rgb = tuple(round(c + (255 - c) * mix) for c in color[:3])
    return (*rgb, *color[3:])


def lane_palette() -> dict[str, tuple[int, int, int]]:
    """State -> colour of an interval lane (each class, automatic and manual)."""
    values, _, colors = lane_states()
    return dict(zip(values, colors, strict=True))


#: The previous generation's lane (``tune``): the class colours at this opacity.
PREVIOUS_ALPHA = round(255 * 0.45)


def dimmed(palette: Mapping[str, Sequence[int]]) -> dict[str, tuple[int, ...]]:
    """``palette`` at :data:`PREVIOUS_ALPHA` opacity."""
    return {s: (*c[:3], PREVIOUS_ALPHA) for s, c in palette.items()}


def lane_columns(palette: Mapping[str, Sequence[int]]) -> list[tuple[str, int]]:
    """The series of a lane: (state, shade 0 or 1) for each state of ``palette``."""
    return [(state, k) for state in palette for k in (0, 1)]


def lane_rows(times: Sequence[int], states: Sequence[str], palette: Mapping[str, Sequence[int]],
              level: float) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """A lane's state changes (``log.state_changes``: a state at each time, "" for none) as
    series values: (times ns, values (rows, series)), series :func:`lane_columns`.

    Each interval is the series of its state and shade (alternating interval by interval)
    at ``level`` from its start to its end, then a row of NaN (a gap: the next interval of
    that series is a line of its own). A state not in ``palette`` is left out.
    """
    columns = {c: i for i, c in enumerate(lane_columns(palette))}
    t_out: list[int] = []
    rows: list[npt.NDArray[np.float64]] = []
    n = 0
    for i, state in enumerate(states[:-1]):
        if not state or state not in palette:
            continue
        row = np.full(len(columns), np.nan)
        row[columns[(state, n % 2)]] = level
        gap = np.full(len(columns), np.nan)
        t_out += [int(times[i]), int(times[i + 1]), int(times[i + 1])]
        rows += [row, row, gap]
        n += 1
    values = np.vstack(rows) if rows else np.empty((0, len(columns)))
    return np.asarray(t_out, np.int64), values


def log_lane_style(rec: rr.RecordingStream, entity: str, name: str,
                   palette: Mapping[str, Sequence[int]] | None = None) -> None:
    """The series names (``name: state``), colours (a lighter shade every other interval)
    and widths (thinner: manual) of a strip lane, static."""
    palette = lane_palette() if palette is None else palette
    cols = lane_columns(palette)
    rec.log(entity, rr.SeriesLines(
        names=[f"{name}: {s}" for s, _ in cols],
        colors=[tuple(palette[s]) if k == 0 else shade(palette[s]) for s, k in cols],
        widths=[MANUAL_LANE_WIDTH if s.endswith(MANUAL_SUFFIX) else LANE_WIDTH
                for s, _ in cols]), static=True)


def log_lane(rec: rr.RecordingStream, entity: str, times: Sequence[int], states: Sequence[str],
             start_ns: int, *, level: float, name: str,
             palette: Mapping[str, Sequence[int]] | None = None, clear: bool = False) -> None:
    """A lane (``log.state_changes``' times, bag ns, and states) on the strip at ``level``;
    ``clear`` first takes back what was logged there (a re-log replaces the lane)."""
    palette = lane_palette() if palette is None else palette
    log_lane_style(rec, entity, name, palette)
    if clear:
        rec.log(entity, rr.Clear(recursive=False))
    t_ns, values = lane_rows(times, states, palette, level)
    if t_ns.size:
        rec.send_columns(entity, indexes=timestamps(t_ns, start_ns),
                         columns=rr.Scalars.columns(scalars=values))


def to_band(values: npt.ArrayLike, band: tuple[float, float], top: float) -> npt.NDArray[np.float64]:
    """``values`` from 0..``top`` onto ``band`` (bottom, top), strip units; ``top`` <= 0: all
    at the band's bottom."""
    v = np.asarray(values, np.float64)
    low, high = band
    if top <= 0 or not np.isfinite(top):
        return np.full(v.shape, low)
    return low + (high - low) * v / top

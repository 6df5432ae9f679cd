"""One instant, one column (issue 16): the time cursor's column measured in every view of the
native layouts, in the real viewer (headless), and the measuring itself checked on pictures
whose answer is known.

``viewer_harness.measure_cursors`` places each view's own screenshot in the window's and
finds the cursor line by its colour; ``screenshots.misaligned`` names a column of views on the
shared time axis whose cursors are more than ``screenshots.ALIGN_PX`` apart.

The viewer tests need a Vulkan driver (Mesa's lavapipe); they skip without one unless
``CONTACT_VIEWER_REQUIRE_VIEWER=1``. ``CONTACT_VIEWER_SHOTS=<dir>`` keeps the pictures.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from PIL import Image
from viewer_harness import (
    HeadlessViewer,
    ViewCursor,
    columns,
    cursor_spread,
    cursor_x,
    locate,
    measure_cursors,
    vulkan_missing,
)

from blueprints import paths
from contact_viewer.commands.tune import TuneSettings, TuneViewer, open_tune

_MISSING = vulkan_missing()
needs_viewer = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)
ROOT = Path(__file__).resolve().parents[2]


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("screenshots",
                                                  ROOT / "examples" / "screenshots.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


shots = sys.modules.get("screenshots") or _load_script()


def _out(tmp_path: Path) -> Path:
    keep = os.environ.get("CONTACT_VIEWER_SHOTS")
    return Path(keep) if keep else tmp_path


# -- the measuring, on pictures whose answer is known ------------------------------------------


def _picture(width: int = 200, height: int = 80) -> np.ndarray:
    rng = np.random.default_rng(7)
    img = np.full((height, width, 3), 13, np.uint8)
    img[:, :, 0] = rng.integers(0, 90, (height, width))  # dark, busy, never cursor-grey
    return img


def test_the_cursor_is_found_by_its_colour_at_its_centre() -> None:
    img = _picture()
    img[10:75, 60:62] = 156  # the viewer's grey line, 2 px wide
    assert cursor_x(img) == pytest.approx(60.5)
    blue = _picture()
    blue[:, 120] = (0, 200, 255)  # the spectrogram's line
    assert cursor_x(blue) == pytest.approx(120.0)


def test_no_cursor_in_a_view_without_a_long_enough_line() -> None:
    img = _picture()
    img[70:80, 30] = 200  # a short grey stroke (a letter), not a line down the view
    assert cursor_x(img) is None


def test_a_view_is_placed_where_it_sits_in_the_window() -> None:
    whole = _picture(400, 300)
    assert locate(whole[40:120, 150:350].copy(), whole) == (150, 40)
    assert locate(_picture(50, 20) + 1, whole) is None


def test_views_stacked_in_a_column_and_their_spread() -> None:
    views = [ViewCursor("a", "TimeSeries", (380, 60, 896, 200), 583.6),
             ViewCursor("b", "TimeSeries", (380, 270, 896, 150), 570.5),
             ViewCursor("left", "2D", (3, 60, 371, 200), 120.0),
             ViewCursor("c", "StateTimeline", (381, 430, 895, 120), None)]
    [column] = columns(views)
    assert [v.name for v in column] == ["a", "b", "c"]
    assert cursor_spread(column) == pytest.approx(13.1)
    assert cursor_spread(column[2:]) is None


# -- in the real viewer ------------------------------------------------------------------------


def _recording(path: Path, layout: rrb.Blueprint) -> Path:
    """Three stacked rows over 10 s (a step in dB, a sine, an interval lane) in ``layout``."""
    rec = rr.RecordingStream(paths.APP_ID, recording_id=f"align-{path.stem}")
    rec.save(path, default_blueprint=layout)
    t = np.arange(0.0, 10.0, 0.01)
    times = [rr.TimeColumn(paths.SECONDS_TIMELINE, duration=(t * 1e9).astype("timedelta64[ns]"))]
    rec.send_columns("/db", indexes=times,
                     columns=rr.Scalars.columns(scalars=np.where(np.sin(t) > 0, -15.0, -48.0)))
    rec.send_columns("/wave", indexes=times, columns=rr.Scalars.columns(scalars=np.sin(t)))
    rec.log("/lane", rr.StateConfiguration(values=["leaf"]), static=True)
    for i in range(10):
        rec.set_time(paths.SECONDS_TIMELINE, duration=float(i))
        rec.log("/lane", rr.StateChange(state="leaf") if i % 2 == 0 else rr.StateChange.cleared())
    rec.flush()
    rec.disconnect()
    return path


def _linked(view: type[rrb.TimeSeriesView] | type[rrb.StateTimelineView], **kwargs: object
            ) -> rrb.View:
    axis = rrb.TimeAxis(link="LinkToGlobal")
    if view is rrb.StateTimelineView:
        return rrb.StateTimelineView(time_view=axis, **kwargs)  # type: ignore[arg-type]
    return rrb.TimeSeriesView(axis_x=axis, **kwargs)  # type: ignore[arg-type]


@needs_viewer
def test_equal_tick_labels_line_up_and_a_state_lane_does_not(tmp_path: Path) -> None:
    # Rows whose y tick labels are alike ("0", "1"; fixed ranges) put the cursor in one
    # column; the envelope's "-20" labels widen its gutter, the lane view has none.
    same = (-0.05, 1.05)
    aligned = rrb.Blueprint(rrb.Vertical(
        _linked(rrb.TimeSeriesView, origin="/wave", name="wave",
                axis_y=rrb.ScalarAxis(range=same, zoom_lock=True)),
        _linked(rrb.TimeSeriesView, origin="/wave", name="wave again",
                axis_y=rrb.ScalarAxis(range=same, zoom_lock=True))), collapse_panels=True)
    misaligned = rrb.Blueprint(rrb.Vertical(
        _linked(rrb.TimeSeriesView, origin="/db", name="dB"),
        _linked(rrb.TimeSeriesView, origin="/wave", name="wave"),
        _linked(rrb.StateTimelineView, origin="/lane", name="lane")), collapse_panels=True)
    spreads = {}
    for name, layout in (("aligned", aligned), ("misaligned", misaligned)):
        rrd = _recording(tmp_path / f"{name}.rrd", layout)
        with shots.silent_audio(), HeadlessViewer([rrd], size=(1280, 800)) as viewer:
            loaded = viewer.wait_loaded()
            viewer.pause_at(loaded, paths.SECONDS_TIMELINE, 3.0)
            png = viewer.screenshot(_out(tmp_path) / f"align_{name}.png")
            found = measure_cursors(viewer, png)
        [column] = columns(found)
        assert all(v.cursor_x is not None for v in column), column
        spreads[name] = cursor_spread(column)
    assert spreads["aligned"] is not None and spreads["aligned"] <= 1.0, spreads
    assert spreads["misaligned"] is not None and spreads["misaligned"] > 10.0, spreads


#: (layout, size) of the native layouts measured: the demo probe bag at its start, middle and
#: end (seconds from the bag's start; negative: from its end).
TIMES_S = (0.5, 7.5, -0.5)
SIZES = ((1280, 800), (1920, 1080))


@pytest.fixture(scope="module")
def native(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The demo's default and model recordings and a tune recording of the same bag."""
    work = tmp_path_factory.mktemp("align-work")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_DATA_HOME", str(work / "xdg"))
        mp.setenv("CONTACT_VIEWER_CACHE", str(work / "cache"))
        made = shots.make_recordings(work)
        bag = next((work / "demo").glob("*probe*.bag"))
        tune = work / "recordings" / "tune.rrd"
        with open_tune(bag, TuneSettings(viewer=TuneViewer(save=tune))):
            pass
    return {"default": made["default"], "model": made["model"], "tune": tune}


def _row_cursors(viewer: HeadlessViewer, png: Path, shared: set[str]) -> list[ViewCursor]:
    """The views on the shared time axis, each cut into :data:`ROWS` horizontal rows (the
    strip's bands: lanes, |F|, envelope), with the cursor's column in each row; the other
    views as :func:`measure_cursors` gives them."""
    with Image.open(png) as img:
        whole = np.asarray(img.convert("RGB"))
    out = []
    for view in measure_cursors(viewer, png):
        if view.view_id not in shared:
            out.append(view)
            continue
        left, top, width, height = view.rect
        for i in range(ROWS):
            y0, y1 = top + i * height // ROWS, top + (i + 1) * height // ROWS
            x = cursor_x(whole[y0:y1, left:left + width])
            out.append(ViewCursor(f"{view.name} (row {i + 1} of {ROWS})", view.view_class,
                                  (left, y0, width, y1 - y0), None if x is None else x + left,
                                  view.view_id))
    return out


#: Rows each view on the shared time axis is cut into for the measure.
ROWS = 4


def _measure(rrd: Path, size: tuple[int, int], out: Path) -> tuple[list[str], list[str]]:
    """(problems, measures) of ``rrd``'s layout at each of :data:`TIMES_S`: a column of views
    (or rows of one view) on the shared time axis whose cursors are more than
    ``shots.ALIGN_PX`` apart, or a row without a cursor; one line of columns a time."""
    expected = shots.blueprint_views(rrd)
    shared = {v.view_id for v in expected if v.shared_time}
    problems, measures = [], []
    with shots.silent_audio(), HeadlessViewer([rrd], size=size, timeout_s=180) as viewer:
        loaded = viewer.wait_loaded()
        _, start, end = loaded.timelines[paths.SECONDS_TIMELINE]
        assert start is not None and end is not None
        for t in TIMES_S:
            at = t if t >= 0 else (end - start) / 1e9 + t
            viewer.pause_at(loaded, paths.SECONDS_TIMELINE, at)
            png = viewer.screenshot(out / f"{rrd.stem}_{size[0]}x{size[1]}_{at:.1f}.png")
            found = _row_cursors(viewer, png, shared)
            rows = [v for v in found if v.view_id in shared]
            if not rows:
                problems.append(f"{png.name}: no view on the shared time axis")
            problems += [f"{png.name}: no cursor in {v.name!r}" for v in rows
                         if v.cursor_x is None]
            problems += [f"{png.name}: {p}" for p in shots.misaligned(found, expected)]
            measures += [f"{png.name}: x = " + ", ".join(
                f"{v.cursor_x:.1f}" if v.cursor_x is not None else "-" for v in column)
                + f" ({len(column)} rows of {column[0].name.split(' (row ')[0][:30]!r}...)"
                for column in columns(found) if any(v.view_id in shared for v in column)]
    return problems, measures


@needs_viewer
@pytest.mark.parametrize("layout", ["default", "model", "tune"])
def test_the_native_layouts_show_one_instant_down_each_column(
        native: dict[str, Path], layout: str, tmp_path: Path) -> None:
    # Every row of the views over the whole bag (the strip's lanes, |F|, probabilities and
    # envelope; any other view stacked with it) shows the cursor at one x.
    problems, measures = [], []
    for size in SIZES:
        found, measured = _measure(native[layout], size, _out(tmp_path))
        problems += found
        measures += measured
    print("\n".join(measures))  # (pytest -s: the table of the report)
    assert problems == []

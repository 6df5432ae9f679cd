"""The README's pictures (``examples/screenshots.py``): each layout of the demo bags renders
whole in the real viewer, headless, and the check behind them fails on a broken layout; the
README shows every layout at both sizes, from files that are there and small.

The viewer tests need a Vulkan driver (Mesa's lavapipe); they skip without one unless
``CONTACT_VIEWER_REQUIRE_VIEWER=1``. ``CONTACT_VIEWER_SHOTS=<dir>`` keeps the pictures.
"""

from __future__ import annotations

import importlib.util
import os
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from PIL import Image
from viewer_harness import vulkan_missing

import blueprints
from blueprints import paths

_MISSING = vulkan_missing()
needs_viewer = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1280, 800)
#: Where the README's pictures are.
IMAGES = ROOT / "docs" / "images"


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("screenshots",
                                                  ROOT / "examples" / "screenshots.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclasses look their module up there)
    spec.loader.exec_module(module)
    return module


shots = _load_script()


def test_the_readme_shows_each_layout_at_both_sizes() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    shown = set(re.findall(r"docs/images/([\w.]+\.png)", readme))
    expected = {f"{layout}_{w}x{h}.png" for layout in shots.LAYOUTS for w, h in shots.SIZES}
    assert expected <= shown, sorted(expected - shown)  # (other pictures may sit beside)
    for name in sorted(expected):
        png = IMAGES / name
        assert png.is_file(), f"{png} is missing: python examples/screenshots.py docs/images"
        with Image.open(png) as img:
            assert img.size == tuple(int(v) for v in name[:-4].split("_")[-1].split("x")), name
        assert png.stat().st_size < 300_000, f"{png}: {png.stat().st_size} bytes"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    work = tmp_path_factory.mktemp("shots-work")
    with pytest.MonkeyPatch.context() as mp:  # no label file or cache of the user's
        mp.setenv("XDG_DATA_HOME", str(work / "xdg"))
        mp.setenv("CONTACT_VIEWER_CACHE", str(work / "cache"))
        return shots.make_recordings(work)


def _out(tmp_path: Path) -> Path:
    keep = os.environ.get("CONTACT_VIEWER_SHOTS")
    return Path(keep) if keep else tmp_path


@needs_viewer
def test_every_layout_of_the_demo_renders_whole(recordings: dict[str, Path],
                                                tmp_path: Path) -> None:
    assert list(recordings) == list(shots.LAYOUTS)
    taken = shots.shoot_all(recordings, _out(tmp_path), sizes=[SIZE])
    assert [s.layout for s in taken] == list(shots.LAYOUTS)
    for shot in taken:
        # (a misaligned stack is issue 16 item 4, measured in tests/viewer/test_alignment.py)
        problems = [p for p in shot.problems if not p.startswith("misaligned stack: ")]
        assert problems == [], f"{shot.png}: {problems}"
        assert shot.png.stat().st_size < 300_000, f"{shot.png} is too large for the README"
    by_layout = {s.layout: {v.origin for v in s.views} for s in taken}

    def under(layout: str, root: str) -> bool:
        return any(o == root or o.startswith(root + "/") for o in by_layout[layout])

    # What each layout is for is on screen: the camera, audio and lanes of the bag, the
    # model's views beside them, the evaluation's confusion matrices and report.
    for root in (paths.CAMERA_ROOT, paths.AUDIO_ROOT, paths.FORCE_ROOT, paths.SEGMENTS_ROOT):
        assert under("default", root) and under("model", root), root
    assert under("model", paths.MODEL_ROOT) and not under("default", paths.MODEL_ROOT)
    assert {paths.SUMMARY_CONFUSION, paths.SUMMARY_BINARY_CONFUSION,
            paths.SUMMARY_REPORT} <= by_layout["evaluation"]


@needs_viewer
def test_a_layout_with_no_data_is_blank_and_its_views_empty(tmp_path: Path) -> None:
    rrd = tmp_path / "empty.rrd"
    rec = rr.RecordingStream(paths.APP_ID, recording_id="screenshots-empty")
    rec.save(rrd, default_blueprint=blueprints.build("default"))
    rec.log(paths.INFO, rr.TextDocument("nothing else was logged"), static=True)
    rec.flush()
    rec.disconnect()
    shot = shots.shoot(rrd, _out(tmp_path) / "broken_empty.png", SIZE, time_s=None)
    assert any(p.startswith("blank: ") for p in shot.problems), shot.problems
    empty = {p for p in shot.problems if ": no data under " in p}
    assert any(p.endswith(f": no data under {paths.SEGMENTS_ROOT}") for p in empty), empty
    assert not any(paths.INFO in p for p in empty)  # the one view with data is not named


@needs_viewer
def test_a_lost_view_is_named(recordings: dict[str, Path], tmp_path: Path) -> None:
    # The demo bag shown with another layout: the views its own blueprint names are gone.
    other = tmp_path / "summary.rbl"
    blueprints.evaluation_summary().save(paths.APP_ID, str(other))
    shot = shots.shoot(recordings["default"], _out(tmp_path) / "broken_lost.png", SIZE,
                       blueprint=other)
    lost = [p for p in shot.problems if p.startswith("lost view ")]
    # (named with the view's class and origin)
    assert any(p.endswith(f"(StateTimeline of {paths.SEGMENTS_ROOT})") for p in lost), lost
    assert any(f"(2D of {paths.CAMERA_ROOT}/" in p for p in lost), lost


@needs_viewer
def test_a_view_whose_contents_hold_no_data_is_named(tmp_path: Path) -> None:
    # A lane view that takes in nothing beside one showing the lane (their origin holds it):
    # the viewer shows its "no state data" hint in the first.
    rrd = tmp_path / "empty_view.rrd"
    layout = rrb.Blueprint(rrb.Vertical(
        rrb.StateTimelineView(origin=paths.SEGMENTS_ROOT, name="lanes"),
        rrb.StateTimelineView(origin=paths.SEGMENTS_ROOT, name="nothing", contents=[])),
        collapse_panels=True)
    rec = rr.RecordingStream(paths.APP_ID, recording_id="screenshots-empty-view")
    rec.save(rrd, default_blueprint=layout)
    rec.log(f"{paths.SEGMENTS_ROOT}/lane", rr.StateConfiguration(values=["leaf"]), static=True)
    for i in range(10):
        rec.set_time("time", duration=i * 0.5)
        rec.log(f"{paths.SEGMENTS_ROOT}/lane",
                rr.StateChange(state="leaf") if i % 2 == 0 else rr.StateChange.cleared())
    rec.flush()
    rec.disconnect()
    shot = shots.shoot(rrd, _out(tmp_path) / "broken_contents.png", SIZE, time_s=1.0)
    empty = [p for p in shot.problems if "contents hold no data" in p]
    assert [p.split(":")[0] for p in empty] == ["view 'nothing'"], shot.problems


@needs_viewer
def test_a_view_reporting_a_problem_is_named(tmp_path: Path) -> None:
    rrd = tmp_path / "bad_frame.rrd"
    layout = rrb.Blueprint(rrb.Horizontal(rrb.Spatial2DView(origin="/camera/bad", name="bad"),
                                          rrb.TimeSeriesView(origin="/force", name="force")),
                           collapse_panels=True)
    rec = rr.RecordingStream(paths.APP_ID, recording_id="screenshots-bad-frame")
    rec.save(rrd, default_blueprint=layout)
    for i in range(20):
        rec.set_time("time", duration=i * 0.1)
        # 4 bytes for a 10x10 RGB frame (300 bytes): the image view cannot show it.
        rec.log("/camera/bad", rr.Image(bytes=b"\x00\x01\x02\x03", width=10, height=10,
                                        color_model="RGB", datatype="u8"))
        rec.log("/force", rr.Scalars(np.sin(i / 3.0)))
    rec.flush()
    rec.disconnect()
    shot = shots.shoot(rrd, _out(tmp_path) / "broken_frame.png", SIZE, time_s=1.0)
    assert any(p.startswith("view 'bad': error: ") for p in shot.problems), shot.problems
    assert not any("'force'" in p for p in shot.problems), shot.problems


@needs_viewer
def test_a_misaligned_stack_is_named(tmp_path: Path) -> None:
    # Rows on the shared time axis whose plots start at different x: a plot with "-20"
    # tick labels (a wide gutter) over a lane view (none). The same rows on their own time
    # axes are not a stack.
    def layout(link: str) -> rrb.Blueprint:
        axis = rrb.TimeAxis(link=link)  # type: ignore[arg-type]
        return rrb.Blueprint(rrb.Vertical(
            rrb.TimeSeriesView(origin="/db", name="dB", axis_x=axis),
            rrb.StateTimelineView(origin="/lane", name="lane", time_view=axis)),
            collapse_panels=True)

    found = {}
    for link in ("LinkToGlobal", "Independent"):
        rrd = tmp_path / f"stack_{link}.rrd"
        rec = rr.RecordingStream(paths.APP_ID, recording_id=f"screenshots-stack-{link}")
        rec.save(rrd, default_blueprint=layout(link))
        rec.log("/lane", rr.StateConfiguration(values=["leaf"]), static=True)
        for i in range(100):
            rec.set_time(paths.SECONDS_TIMELINE, duration=i * 0.1)
            rec.log("/db", rr.Scalars(-15.0 if (i // 20) % 2 else -48.0))
            if i % 20 == 0:
                rec.log("/lane", rr.StateChange(state="leaf") if (i // 20) % 2
                        else rr.StateChange.cleared())
        rec.flush()
        rec.disconnect()
        shot = shots.shoot(rrd, _out(tmp_path) / f"broken_stack_{link}.png", SIZE, time_s=3.0)
        found[link] = [p for p in shot.problems if p.startswith("misaligned stack: ")]
    assert len(found["LinkToGlobal"]) == 1, found
    assert "in 'dB'" in found["LinkToGlobal"][0] and "in 'lane'" in found["LinkToGlobal"][0]
    assert found["Independent"] == [], found

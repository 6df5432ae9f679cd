"""The real Rerun viewer, headless, renders a small recording; a blank screen is told apart.

Needs a Vulkan driver (Mesa's lavapipe: Debian ``mesa-vulkan-drivers``, which CI installs).
Set ``CONTACT_VIEWER_SHOTS=<dir>`` to keep the screenshots for a look.
Without a driver the tests skip, unless ``CONTACT_VIEWER_REQUIRE_VIEWER=1`` (as in CI).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from viewer_harness import (
    HeadlessViewer,
    capture_recording,
    looks_rendered,
    render_metrics,
    screenshot_recording,
    vulkan_missing,
)

_MISSING = vulkan_missing()
# CI sets CONTACT_VIEWER_REQUIRE_VIEWER=1 (it installs the driver): there a missing driver
# fails these tests (ViewerError from the harness) instead of skipping them.
pytestmark = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)

APP_ID = "contact_viewer"
T0 = np.datetime64("2024-05-01T12:00:00", "ns")
SIZE = (1600, 1000)


def _shots_dir(tmp_path: Path) -> Path:
    keep = os.environ.get("CONTACT_VIEWER_SHOTS")
    return Path(keep) if keep else tmp_path


def _write_real_recording(path: Path) -> None:
    """A 2 s recording like the app's: camera frames, a 3-channel force series, a phase lane."""
    blueprint = rrb.Blueprint(
        rrb.Vertical(
            rrb.Spatial2DView(origin="/camera", name="camera"),
            rrb.TimeSeriesView(origin="/force", name="force"),
            rrb.StateTimelineView(origin="/phase", name="phase"),
            row_shares=[3, 3, 1],
        ),
        collapse_panels=True,
    )
    rec = rr.RecordingStream(APP_ID, recording_id="headless-test")
    rec.save(path, default_blueprint=blueprint)
    rec.set_log_time_enabled(False)

    for i in range(5):
        rec.set_time("bag_time", timestamp=T0 + np.timedelta64(i * 500, "ms"))
        frame = np.zeros((120, 160, 3), np.uint8)
        frame[..., 2] = 60 + 30 * i
        frame[30:90, 20 + 25 * i : 50 + 25 * i] = (250, 200, 30)
        rec.log("/camera", rr.Image(frame))

    n = 2001
    stamps = T0 + (np.arange(n) * 1_000_000).astype("timedelta64[ns]")
    t = np.arange(n) / 1000.0
    force = np.stack(
        [np.sin(2 * np.pi * 1.5 * t), 0.5 * np.cos(2 * np.pi * 3 * t), np.exp(-t) - 0.5], axis=1
    )
    rec.log(
        "/force",
        rr.SeriesLines(
            names=["fx", "fy", "fz"], colors=[[230, 80, 80], [80, 200, 80], [80, 140, 240]]
        ),
        static=True,
    )
    rec.send_columns(
        "/force",
        indexes=[rr.TimeColumn("bag_time", timestamp=stamps)],
        columns=rr.Scalars.columns(scalars=force),
    )

    rec.log(
        "/phase",
        rr.StateConfiguration(values=["free", "contact"], colors=[[70, 90, 200], [220, 70, 60]]),
        static=True,
    )
    for ms, state in ((0, "free"), (700, "contact"), (1400, "free")):
        rec.set_time("bag_time", timestamp=T0 + np.timedelta64(ms, "ms"))
        rec.log("/phase", rr.StateChange(state=state))
    rec.set_time("bag_time", timestamp=T0 + np.timedelta64(1900, "ms"))
    rec.log("/phase", rr.StateChange.cleared())
    rec.flush()


def _write_empty_recording(path: Path) -> None:
    rec = rr.RecordingStream(APP_ID, recording_id="headless-empty")
    rec.save(path)
    rec.flush()


def test_real_recording_renders_and_empty_one_does_not(tmp_path: Path) -> None:
    shots = _shots_dir(tmp_path)
    real_rrd, empty_rrd = tmp_path / "real.rrd", tmp_path / "empty.rrd"
    _write_real_recording(real_rrd)
    _write_empty_recording(empty_rrd)

    capture = capture_recording(real_rrd, shots / "real.png", size=SIZE, time_s=1.0)

    assert capture.png.read_bytes().startswith(b"\x89PNG")
    from PIL import Image

    with Image.open(capture.png) as img:
        assert img.size == SIZE
    assert capture.recording.timelines["bag_time"][1:] == (
        int(T0.astype(np.int64)),
        int((T0 + np.timedelta64(2000, "ms")).astype(np.int64)),
    )
    assert capture.cursor == int((T0 + np.timedelta64(1000, "ms")).astype(np.int64))
    # The embedded blueprint is the one in use, and every view is healthy.
    assert sorted(name for _, name in capture.recording.views) == ["camera", "force", "phase"]
    assert capture.recording.view_reports == []
    ok, reason = looks_rendered(capture.png)
    assert ok, reason

    empty_png = screenshot_recording(empty_rrd, shots / "empty.png", size=SIZE)
    ok, reason = looks_rendered(empty_png)
    assert not ok, f"an empty viewer passed the render check: {reason}"

    # The check is not marginal on this data: each measure clears its mark with room.
    real, empty = render_metrics(capture.png), render_metrics(empty_png)
    assert real.colourful_fraction > 5 * empty.colourful_fraction, (real, empty)
    assert real.busy_tiles > empty.busy_tiles + 0.2, (real, empty)


def test_viewer_process_is_gone_after_close(tmp_path: Path) -> None:
    rrd = tmp_path / "empty.rrd"
    _write_empty_recording(rrd)
    with HeadlessViewer([rrd], size=(640, 400), timeout_s=30) as viewer:
        pid = viewer.pid
        assert pid is not None
        viewer.wait_loaded()
    # Nothing is left in the viewer's process group (it was the group leader).
    assert _processes_in_group(pid) == [], "viewer processes left running"
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def _processes_in_group(pgid: int) -> list[int]:
    """Pids whose process group is ``pgid`` (from /proc; CI images may lack ``ps``)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # exited meanwhile
            continue
        if int(fields[2]) == pgid:  # fields after "(comm)": state, ppid, pgrp, ...
            found.append(int(stat.parent.name))
    return found

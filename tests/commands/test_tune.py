"""``commands.tune.open_tune``: the tune session in its viewer, from typed settings.

Robot bags as the recorder writes them (44.1 kHz stereo float, 8192-sample buffers in
bursts, no AudioInfo: the reader is told the format); the recording goes to an .rrd file, or
nowhere when no viewer can start.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import shutil
from pathlib import Path

import psutil
import pyarrow as pa
import pytest
import rerun as rr
from command_bags import ROBOT_READ, assert_planted
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.tune import TuneSettings, TuneViewer, open_tune
from contact_viewer.errors import ConfigError
from contact_viewer.segments.params import PRESETS
from contact_viewer.synthetic import BagTruth


def settings(tmp_path: Path, explicit: dict[str, float] | None = None) -> TuneSettings:
    return TuneSettings(bags=BagSettings(read=ROBOT_READ, labels_dir=tmp_path / "labels"),
                        viewer=TuneViewer(save=tmp_path / "tune.rrd"), user="ana",
                        explicit=explicit or {})


def test_open_tune_reads_the_bag_and_the_label_file_wins(robot_bag: BagTruth,
                                                         tmp_path: Path) -> None:
    with open_tune(robot_bag.path, settings(tmp_path)) as run:
        session = run.live.session
        assert run.viewer is None and run.live.cursor is None and run.pending == {}
        assert_planted([(s.start_s, s.end_s) for s in session.generation.segments if s.contact])
        session.set_param("alpha", 0.3)
    assert (tmp_path / "tune.rrd").stat().st_size > 0

    # The label file's alpha (0.3) wins over the default; one given explicitly is pending,
    # for the front end to set as one change; one equal to the file's is not.
    explicit = {"alpha_offset": 0.2, "beta_factor": PRESETS["paper"].beta_factor}
    with open_tune(robot_bag.path, settings(tmp_path, explicit=explicit)) as run:
        assert run.live.session.params.alpha_offset == 0.3
        assert run.pending == {"alpha_offset": 0.2}


def test_the_frames_follow_the_opened_session_and_a_save_gets_them_all(
        robot_bag: BagTruth, tmp_path: Path) -> None:
    """The session opens from a pass without frames (their times kept); the frames' own
    pass (on a thread) is waited for at close when saving: the .rrd holds every frame, at
    the times of the one-pass view."""
    with open_tune(robot_bag.path, settings(tmp_path)) as run:
        frames = run.live.frames
        assert frames is not None and frames.rec is run.live.rec
        assert run.live.view.frames_logged == 0  # none in the opening pass
        assert run.live.session.timebase is not None
        assert len(run.live.session.bag.data.image_times_ns) == robot_bag.image_times_ns.size
    assert not frames.running and frames.error is None
    assert frames.count == robot_bag.image_times_ns.size > 0
    camera = paths.camera(robot_bag.image_topic or "")
    times = sorted(
        t for c in RrdReader(tmp_path / "tune.rrd").stream().filter(content=camera).to_chunks()
        if not c.is_static
        for t in c.to_record_batch().column("bag_time").cast(pa.int64()).to_pylist())
    assert times == robot_bag.image_times_ns.tolist()


def test_a_rbl_layout_or_two_viewers_are_refused_before_any_work(robot_bag: BagTruth,
                                                                tmp_path: Path) -> None:
    layout = tmp_path / "mine.rbl"
    layout.write_bytes(b"")
    bad = TuneSettings(bags=BagSettings(read=ROBOT_READ, labels_dir=tmp_path / "labels"),
                       viewer=TuneViewer(save=tmp_path / "x.rrd", blueprint=str(layout)))
    with pytest.raises(ConfigError, match=r"a \.rbl file cannot do that"):
        open_tune(robot_bag.path, bad)
    assert not (tmp_path / "labels").exists() and not (tmp_path / "x.rrd").exists()
    with pytest.raises(ConfigError, match="choose one viewer, not headless and save"):
        TuneViewer(headless=True, save=tmp_path / "x.rrd")


def _rss_after_release(rec: rr.RecordingStream) -> int:
    """This process's resident memory (bytes) once the recording is flushed and freed memory
    is handed back to the OS (glibc's ``malloc_trim``, where there is one)."""
    rec.flush()
    gc.collect()
    libc = ctypes.util.find_library("c")
    if libc is not None and hasattr(ctypes.CDLL(libc), "malloc_trim"):
        ctypes.CDLL(libc).malloc_trim(0)
    return int(psutil.Process().memory_info().rss)


def test_tune_without_a_viewer_keeps_bounded_memory(robot_bag: BagTruth, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A headless viewer that cannot start (here a "viewer" that exits at once, as one
    without Vulkan would fail): tune goes on without one, and 150 threshold changes leave
    the memory where it was. Each generation logged is ~140 kB in memory; the recording
    that kept them all (``memory_recording``) grew this process by ~21 MB over these 150."""
    false = shutil.which("false")
    assert false is not None
    monkeypatch.setenv("RERUN_CLI_PATH", false)
    progress = Progress()
    headless = TuneSettings(bags=BagSettings(read=ROBOT_READ, labels_dir=tmp_path / "labels"),
                            viewer=TuneViewer(headless=True))
    with open_tune(robot_bag.path, headless, progress=progress) as run:
        assert run.viewer is None and run.live.cursor is None
        assert any("tuning without a viewer" in m for m in progress.messages), progress.messages
        session = run.live.session
        for i in range(200):
            if i == 50:  # past the first changes' one-off allocations
                before = _rss_after_release(run.live.rec)
            session.set_param("alpha_offset", 0.3 + 0.001 * (i % 100))
        growth = _rss_after_release(run.live.rec) - before
        assert session.generation.number == 200
    assert growth < 8e6, f"{growth / 1e6:.1f} MB more after 150 changes"

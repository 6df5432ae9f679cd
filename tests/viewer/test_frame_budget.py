"""A live viewer's camera frames thinned to a byte budget (``viewer.frame_budget``), and a
tune session's recording for a live viewer: thinned frames, nothing its layout does not show.

The budget is checked on frame sequences shaped like a camera's (30 fps, JPEG-sized), then on
a real bag: its recording written to an .rrd and read back, the frames' bytes summed from the
JPEG blobs there (an oracle independent of the budget's own count)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import RrdReader

import blueprints
from blueprints import paths
from contact_viewer.bag.ros1_messages import MessageColumn
from contact_viewer.session.settings import SessionSettings
from contact_viewer.streams.types import EncodedFrames, ImageFrame
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.bag_view import OMITTABLE
from contact_viewer.viewer.frame_budget import LIVE_FRAME_BUDGET_BYTES, FrameBudget, frame_bytes
from contact_viewer.viewer.layout import TuneLayout
from contact_viewer.viewer.tune import live_viewer_limits, open_live_tune

START_NS = 1_700_000_000 * NS_PER_S


def _camera(seconds: float, *, fps: float = 30.0, size: int = 40_000, topic: str = "/cam",
            seed: int = 0) -> list[ImageFrame]:
    """Frames of ``size`` bytes +- 20 % (as a JPEG's vary) every 1 / fps s."""
    rng = np.random.default_rng(seed)
    n = int(seconds * fps)
    sizes = (size * rng.uniform(0.8, 1.2, n)).astype(int)
    return [ImageFrame(START_NS + int(k / fps * NS_PER_S), topic, encoded=bytes(int(s)),
                       media_type="image/jpeg") for k, s in enumerate(sizes)]


def test_a_take_whose_frames_fit_is_sent_whole() -> None:
    frames = _camera(60.0)  # 1800 frames, ~72 MB
    budget = FrameBudget(LIVE_FRAME_BUDGET_BYTES, START_NS, 60.0)
    assert all(budget.admits(f) for f in frames)
    assert not budget.thinned and budget.describe() == "all 1800 logged"


def test_a_long_take_is_thinned_evenly_to_the_budget() -> None:
    seconds, limit = 1800.0, 64 << 20
    frames = _camera(seconds)  # 54,000 frames, ~2.2 GB
    budget = FrameBudget(limit, START_NS, seconds)
    kept = [f for f in frames if budget.admits(f)]
    sent = sum(frame_bytes(f) for f in kept)
    assert limit - 2 * 48_000 <= sent <= limit + 48_000  # all of it used, a frame more at most
    assert budget.kept == len(kept) and budget.seen == len(frames) and budget.thinned
    times = np.array([f.t_ns for f in kept]) / NS_PER_S - START_NS / NS_PER_S
    gaps = np.diff(times)
    mean_gap = seconds / len(kept)
    # spread over the whole take at an even rate, not the budget's worth of its start
    assert times[0] == 0.0 and times[-1] > seconds - 2 * mean_gap
    assert gaps.max() < 2.0 * mean_gap, (gaps.max(), mean_gap)
    # within each tenth of the take, about a tenth of the frames
    per_tenth = np.histogram(times, bins=10, range=(0.0, seconds))[0]
    assert per_tenth.min() >= 0.85 * len(kept) / 10
    assert f"{len(kept)} of 54000 logged" in budget.describe()


def test_two_cameras_share_the_budget_evenly() -> None:
    seconds, limit = 600.0, 32 << 20
    a, b = _camera(seconds, topic="/a", seed=1), _camera(seconds, topic="/b", size=20_000,
                                                          seed=2)
    budget = FrameBudget(limit, START_NS, seconds, topics=2)
    merged = sorted(a + b, key=lambda f: f.t_ns)
    kept = [f for f in merged if budget.admits(f)]
    for topic in ("/a", "/b"):
        sent = sum(frame_bytes(f) for f in kept if f.topic == topic)
        assert limit / 2 - 2 * 48_000 <= sent <= limit / 2 + 48_000, topic


def test_a_chunk_s_frames_are_admitted_as_one_at_a_time() -> None:
    """``admitted`` (a chunk's compressed frames at once) keeps the frames, and counts them,
    as ``admits`` does frame by frame."""
    seconds, limit = 600.0, 16 << 20
    frames = _camera(seconds)
    one = FrameBudget(limit, START_NS, seconds)
    kept_one = [f.t_ns for f in frames if one.admits(f)]
    chunked = FrameBudget(limit, START_NS, seconds)
    kept: list[int] = []
    for lo in range(0, len(frames), 23):
        part = frames[lo:lo + 23]
        sizes = [len(f.encoded or b"") for f in part]
        ends = np.cumsum(sizes)
        chunk = EncodedFrames("/cam", MessageColumn(
            b"".join(f.encoded or b"" for f in part), np.stack([ends - sizes, ends], axis=1),
            np.array([f.t_ns for f in part], np.int64)), "image/jpeg")
        kept += chunked.admitted(chunk).pictures.times.tolist()
    assert kept == kept_one and 0 < len(kept) < len(frames)
    assert (chunked.seen, chunked.kept, chunked.describe()) == (one.seen, one.kept,
                                                               one.describe())


def test_decoded_frames_count_at_their_compressed_size_unless_sent_raw() -> None:
    frame = ImageFrame(START_NS, "/cam", pixels=np.zeros((480, 640, 3), np.uint8))
    assert frame_bytes(frame) == 640 * 480 * 3 // 15
    assert frame_bytes(frame, raw=True) == 640 * 480 * 3


def test_the_audio_layout_shows_neither_the_mel_at_the_cursor_nor_the_force_panels() -> None:
    audio, default = TuneLayout("audio"), TuneLayout("default")
    assert audio.unshown() == OMITTABLE == {paths.MEL_LIVE, paths.FORCE_ROOT}
    assert default.unshown() == frozenset()  # it has a mel tab and force panels
    assert live_viewer_limits(audio) == (LIVE_FRAME_BUDGET_BYTES, OMITTABLE)
    assert live_viewer_limits(audio, all_frames=True) == (None, OMITTABLE)
    layout = blueprints.build("audio", tune=blueprints.TuneGenerations(1, 0))
    for shown in (paths.MEL_FULL, paths.STRIP_FORCE, paths.AUDIO_CLIP, paths.AUDIO_WAVEFORM,
                  paths.AUDIO_ENVELOPE_DB_ROOT, paths.INFO):
        assert blueprints.shows(layout, shown), shown


def _rows(rrd: Path) -> dict[str, list[pa.RecordBatch]]:
    out: dict[str, list[pa.RecordBatch]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        if not chunk.is_static:
            out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def _jpeg_sizes(batches: list[pa.RecordBatch]) -> list[int]:
    """The bytes of each frame's blob in these camera rows."""
    sizes = []
    for batch in batches:
        name = next(n for n in batch.schema.names if n.endswith(":blob"))
        sizes += [len(row[0]) for row in batch.column(name).to_pylist()]
    return sizes


def _open(bag: Path, rrd: Path, labels: Path, **kwargs: object) -> list[str]:
    """A tune session of ``bag`` with its frames, its recording written to ``rrd``; the
    frames' pass waited for. Returns what it says of the frames."""
    rec = rr.RecordingStream(paths.APP_ID, recording_id=rrd.stem)
    rec.save(rrd)
    live = open_live_tune(bag, rec, settings=SessionSettings(labels_dir=labels), user="t",
                          frames_to=rec, **kwargs)  # type: ignore[arg-type]
    live.end_frames(wait=True)
    assert live.frames is not None
    said = [live.frames.describe(), str(live.frames.count)]
    rec.flush()
    rec.disconnect()
    return said


def test_a_live_tune_recording_has_thinned_frames_and_only_what_its_layout_shows(
        make_bag: Callable[..., BagTruth], tmp_path: Path) -> None:
    """The recording a live viewer of ``tune`` gets, written to a file to read it back:
    frames thinned to the budget (their JPEG bytes summed from the .rrd), no mel window at
    the cursor and no force panels' series, the strip's |F| and the whole-bag mel kept; the
    same session saved keeps everything."""
    truth = make_bag(duration_s=20.0, fps=15.0, image_encoding="jpeg", width=320,
                     height=240, contacts=((5.0, 8.0),))
    camera = paths.camera(truth.image_topic or "")
    n_frames = truth.image_times_ns.size
    whole_said = _open(truth.path, tmp_path / "whole.rrd", tmp_path / "a")
    whole = _rows(tmp_path / "whole.rrd")
    sizes = _jpeg_sizes(whole[camera])
    assert len(sizes) == n_frames > 0 and whole_said[0] == f"all {n_frames} logged"
    assert paths.MEL_LIVE in whole and paths.FORCE_XYZ in whole

    limit = sum(sizes) // 3
    said = _open(truth.path, tmp_path / "live.rrd", tmp_path / "b", frames_budget_bytes=limit,
                 omit=TuneLayout("audio").unshown())
    rows = _rows(tmp_path / "live.rrd")
    sent = _jpeg_sizes(rows[camera])
    assert str(len(sent)) == said[1]
    assert 0.25 * n_frames < len(sent) < 0.45 * n_frames
    assert limit - 2 * max(sizes) <= sum(sent) <= limit + max(sizes)
    assert f"{len(sent)} of {n_frames} logged" in said[0]
    for left_out in (paths.MEL_LIVE, paths.FORCE_XYZ, paths.TORQUE_XYZ, paths.FORCE_MAGNITUDE):
        assert left_out not in rows, left_out
    for kept in (paths.STRIP_FORCE, paths.AUDIO_WAVEFORM, paths.MEL_FULL_CURSOR):
        assert kept in rows, kept

"""One pass over real ROS 1 and ROS 2 bags: times, topics, wrench, header clock, damage."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader

from contact_viewer.bag import ros1_messages
from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag, read_frames
from contact_viewer.streams.types import EncodedFrames, ImageFrame
from contact_viewer.synthetic import BagTruth


def _wrench_reference(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(receive times, header stamps or empty, (n, 6) values) of /ft_sensor via plain rosbags."""
    times, stamps, values = [], [], []
    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == "/ft_sensor"]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            w = getattr(msg, "wrench", msg)
            if hasattr(msg, "header"):
                stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            times.append(t_ns)
            values.append([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])
    return np.array(times, np.int64), np.array(stamps, np.int64), np.array(values)


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag"])
def test_read_ros1_and_ros2(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    roles_seen: list[StreamRoles] = []
    frames: list[ImageFrame] = []

    data = read_bag(truth.path, frame_sink=frames.append, roles_sink=roles_seen.append)

    assert data.path == truth.path
    assert (data.start_ns, data.end_ns) == (truth.start_ns, truth.end_ns)
    assert data.duration_s == pytest.approx((truth.end_ns - truth.start_ns) / 1e9)
    assert data.audio_offset_s == pytest.approx((truth.audio_t0_ns - truth.start_ns) / 1e9)
    assert {t.topic: t.msgtype for t in data.topics} == truth.topics
    counts = {t.topic: t.count for t in data.topics}
    assert counts["/audio"] == truth.n_audio_messages
    assert counts["/ft_sensor"] == truth.n_wrench
    assert counts[truth.image_topic] == truth.image_times_ns.size
    rates = {t.topic: t.rate_hz for t in data.topics}
    assert rates[truth.image_topic] == pytest.approx(truth.spec.fps, rel=1e-3)
    assert rates["/ft_sensor"] == pytest.approx(truth.spec.wrench_rate, rel=1e-3)

    assert data.roles is not None and roles_seen == [data.roles]
    assert data.roles.audio == "/audio" and data.roles.audio_info == "/audio_info"
    assert data.roles.wrench == "/ft_sensor"
    assert data.roles.image == truth.image_topic == data.image_topic
    np.testing.assert_array_equal(data.image_times_ns, truth.image_times_ns)
    assert len(frames) == truth.image_times_ns.size
    assert data.audio is not None and data.audio.n_samples == truth.n_audio_samples
    assert data.wrench is not None and data.wrench.t_ns.size == truth.n_wrench
    assert data.warnings == []


@pytest.mark.parametrize("stamped", [True, False], ids=["WrenchStamped", "Wrench"])
def test_wrench_six_series_and_force_magnitude(stamped: bool,
                                                make_bag: Callable[..., BagTruth]) -> None:
    truth = make_bag(wrench_stamped=stamped, duration_s=2.0, contacts=((0.6, 1.4),),
                     image_encoding=None, label="trunk")
    assert truth.topics["/ft_sensor"] == ("geometry_msgs/msg/WrenchStamped" if stamped
                                          else "geometry_msgs/msg/Wrench")
    times, stamps, values = _wrench_reference(truth.path)
    assert stamps.size == (times.size if stamped else 0)

    wrench = read_bag(truth.path).wrench

    assert wrench is not None and wrench.topic == "/ft_sensor"
    assert wrench.values.shape == (truth.n_wrench, 6)
    np.testing.assert_array_equal(wrench.t_ns, times)
    np.testing.assert_array_equal(wrench.values, values)
    np.testing.assert_allclose(wrench.force_magnitude, np.sqrt((values[:, :3] ** 2).sum(axis=1)))
    # The press shows in |F|: larger inside the planted contact than before it.
    t_s = (wrench.t_ns - truth.start_ns) / 1e9
    (c0, c1), = truth.contacts_s
    inside = wrench.force_magnitude[(t_s > c0 + 0.2) & (t_s < c1 - 0.2)]
    before = wrench.force_magnitude[t_s < c0 - 0.1]
    assert inside.mean() > before.mean() + 5.0


def test_header_clock_shifts_times(make_bag: Callable[..., BagTruth]) -> None:
    offset = 50_000_000  # 50 ms: more than a frame period at 30 fps
    truth = make_bag(header_offset_ns=offset, audio_stamped=True, duration_s=1.5,
                     contacts=((0.4, 1.0),))
    receive = read_bag(truth.path)
    header = read_bag(truth.path, ReadOptions(clock="header"))

    np.testing.assert_array_equal(receive.image_times_ns, truth.image_times_ns)
    np.testing.assert_array_equal(header.image_times_ns, truth.image_times_ns - offset)
    assert receive.wrench is not None and header.wrench is not None
    np.testing.assert_array_equal(header.wrench.t_ns, receive.wrench.t_ns - offset)
    assert receive.audio is not None and header.audio is not None
    assert receive.audio.t0_ns == truth.audio_t0_ns
    assert header.audio.t0_ns == truth.audio_t0_ns - offset
    for data in (receive, header):
        drift = [w for w in data.warnings if "header stamp" in w]
        assert any(w.startswith(f"camera {truth.image_topic}") for w in drift)
        assert any(w.startswith("force /ft_sensor") for w in drift)
        assert all("50.0 ms" in w and "--clock" in w for w in drift)


def test_no_drift_warning_within_a_frame_period(make_bag: Callable[..., BagTruth]) -> None:
    truth = make_bag(header_offset_ns=10_000_000, duration_s=1.0, contacts=((0.3, 0.7),))
    data = read_bag(truth.path, ReadOptions(clock="header"))
    np.testing.assert_array_equal(data.image_times_ns, truth.image_times_ns - 10_000_000)
    assert not [w for w in data.warnings if "vary by" in w or "s from the receive" in w]


def test_header_clock_on_audio_data_without_header_uses_receive_time(
        ros1_bag: BagTruth) -> None:
    data = read_bag(ros1_bag.path, ReadOptions(clock="header"))
    assert data.audio is not None and data.audio.t0_ns == ros1_bag.audio_t0_ns


def test_corrupt_lz4_chunk_keeps_the_messages_before_it(
        make_bag: Callable[..., BagTruth], tmp_path: Path) -> None:
    truth = make_bag(compression="lz4", duration_s=3.0, contacts=((1.0, 2.0),))
    with Reader(truth.path) as reader:
        infos = sorted(reader.chunk_infos, key=lambda c: c.pos)
        assert len(infos) >= 3
        k = len(infos) // 2
        datapos = reader.chunks[infos[k].pos].datapos
        cut_ns = infos[k].start_time
    damaged = bytearray(truth.path.read_bytes())
    damaged[datapos : datapos + 4] = b"\xff" * 4
    bad = tmp_path / "bad_leaf1.bag"
    bad.write_bytes(bytes(damaged))

    data = read_bag(bad)

    assert any(str(bad) in w and "damaged chunk" in w for w in data.warnings)
    assert 0 < data.image_times_ns.size < truth.image_times_ns.size
    assert data.image_times_ns.max() < cut_ns
    assert data.audio is not None and 0 < data.audio.n_samples < truth.n_audio_samples


@pytest.mark.parametrize("clock", ["receive", "header"])
@pytest.mark.parametrize("offset_ns", [50_000_000, 100 * 10**9])  # 100 s: a foreign clock
@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("encoding", ["jpeg", "rgb8"])  # CompressedImage, Image
def test_the_frames_pass_gives_the_frames_of_the_whole_pass(
        make_bag: Callable[..., BagTruth], clock: str, offset_ns: int, ros_version: int,
        encoding: str) -> None:
    """read_frames (the camera topics alone, after a pass without frames) hands over the
    frames read_bag's pass does, at the same times and with the same bytes: header stamps
    used under --clock header, and anchored alike when they are on a foreign clock."""
    truth = make_bag(ros_version=ros_version, header_offset_ns=offset_ns, duration_s=1.0,
                     contacts=((0.3, 0.7),), image_encoding=encoding)
    options = ReadOptions(clock=clock)
    whole: list[ImageFrame] = []
    data = read_bag(truth.path, options, frame_sink=whole.append)
    later: list[ImageFrame] = []
    done = read_frames(truth.path, data.roles, options, later.append)
    assert done.count == len(later) == len(whole) == truth.image_times_ns.size > 0
    assert [(f.t_ns, f.topic, f.encoded, f.media_type) for f in later] == [
        (f.t_ns, f.topic, f.encoded, f.media_type) for f in whole]
    assert all(np.array_equal(a.pixels, b.pixels) for a, b in zip(later, whole, strict=True)
               if a.pixels is not None or b.pixels is not None)
    shift = offset_ns if clock == "header" and offset_ns < 5 * 10**9 else 0
    assert [f.t_ns for f in later] == (truth.image_times_ns - shift).tolist()
    # The frames are the messages' own, as rosbags deserializes them (the passes read a
    # CompressedImage's fields without it): the JPEG bytes, or the rgb8 pixels.
    with AnyReader([truth.path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == truth.image_topic]
        msgs = [reader.deserialize(raw, c.msgtype)
                for c, _, raw in reader.messages(connections=conns)]
    if encoding == "jpeg":
        assert [bytes(m.data) for m in msgs] == [f.encoded for f in later]
    else:
        assert all(np.array_equal(f.pixels, m.data.reshape(m.height, m.width, 3))
                   for f, m in zip(later, msgs, strict=True))
    assert sorted(f.t_ns for f in later) == data.image_times_ns.tolist()
    stopped = read_frames(truth.path, data.roles, options, later.append,
                          should_stop=lambda: len(later) >= len(whole) + 3)
    # A ROS 1 chunk's compressed frames are handed over at once, so the stop is seen before
    # the next chunk's; the others' before the next frame.
    per_chunk = (_frames_per_chunk(truth.path, truth.image_topic or "")
                 if ros_version == 1 and encoding == "jpeg" else [1] * len(whole))
    assert stopped.count == next(n for n in itertools.accumulate(per_chunk) if n >= 3)


def _frames_per_chunk(path: Path, topic: str) -> list[int]:
    """Messages of ``topic`` in each chunk of a ROS 1 bag, in the file's order (rosbags'
    index)."""
    with Reader(path) as reader:
        conn = next(c for c in reader.connections if c.topic == topic)
        pos = [entry.chunk_pos for entry in reader.indexes[conn.id]]
    return [pos.count(p) for p in sorted(set(pos))]


def test_a_stop_ends_the_frames_pass_at_the_next_chunk(
        make_bag: Callable[..., BagTruth]) -> None:
    """``read_frames`` hands a ROS 1 chunk's JPEGs over at once and asks ``should_stop``
    before each chunk: a bag of several chunks stops after the first."""
    truth = make_bag(duration_s=3.0, width=640, height=480, image_encoding="jpeg",
                     contacts=((1.0, 2.0),))
    per_chunk = _frames_per_chunk(truth.path, truth.image_topic or "")
    assert len(per_chunk) >= 3, per_chunk
    data = read_bag(truth.path)
    got: list[ImageFrame] = []
    done = read_frames(truth.path, data.roles, None, got.append,
                       should_stop=lambda: bool(got))
    assert done.count == len(got) == per_chunk[0] < sum(per_chunk)


class _ColumnSink:
    """A frame sink that takes a chunk's compressed frames at once (``add_encoded``),
    keeping each frame's time, bytes (copied during the call) and media type."""

    def __init__(self) -> None:
        self.frames: list[tuple[int, bytes | None, str | None]] = []
        self.calls = 0

    def __call__(self, frame: ImageFrame) -> None:
        self.frames.append((frame.t_ns, frame.encoded, frame.media_type))

    def add_encoded(self, frames: EncodedFrames) -> None:
        self.calls += 1
        pictures = frames.pictures
        self.frames += [(t, bytes(pictures.buffer[s:e]), frames.media_type) for t, (s, e) in zip(
            pictures.times.tolist(), pictures.spans.tolist(), strict=True)]


@pytest.mark.parametrize("offset_ns", [7_000_000, 100 * 10**9])  # 100 s: a foreign clock
@pytest.mark.parametrize("clock", ["receive", "header"])
def test_a_column_sink_gets_the_frames_one_at_a_time_gives(
        make_bag: Callable[..., BagTruth], monkeypatch: pytest.MonkeyPatch, clock: str,
        offset_ns: int) -> None:
    """A ROS 1 bag's JPEGs handed over a chunk at a time are the frames, times and bytes
    that reading the bag with rosbags' ``messages``, one message at a time, gives (and
    rosbags' messages hold, at the bag's own times), and the pass's result is the same."""
    truth = make_bag(duration_s=3.0, width=640, height=480, image_encoding="jpeg",
                     header_offset_ns=offset_ns, contacts=((1.0, 2.0),))
    options = ReadOptions(clock=clock)
    columns = _ColumnSink()
    by_columns = read_bag(truth.path, options, frame_sink=columns)
    with monkeypatch.context() as m:  # rosbags' reading, one message at a time
        m.setattr(ros1_messages, "can_read", lambda reader: False)
        one: list[ImageFrame] = []
        by_one = read_bag(truth.path, options, frame_sink=one.append)
    assert columns.calls == len(_frames_per_chunk(truth.path, truth.image_topic or "")) > 2
    assert columns.frames == [(f.t_ns, f.encoded, f.media_type) for f in one]
    shift = offset_ns if clock == "header" and offset_ns < 5 * 10**9 else 0
    assert [f[0] for f in columns.frames] == (truth.image_times_ns - shift).tolist()
    with AnyReader([truth.path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == truth.image_topic]
        assert [bytes(reader.deserialize(raw, c.msgtype).data) for c, _, raw in
                reader.messages(connections=conns)] == [f[1] for f in columns.frames]
    assert np.array_equal(by_columns.image_times_ns, by_one.image_times_ns)
    assert by_columns.warnings == by_one.warnings
    assert [(t.topic, t.count, t.rate_hz) for t in by_columns.topics] == [
        (t.topic, t.count, t.rate_hz) for t in by_one.topics]
    later = _ColumnSink()
    assert read_frames(truth.path, by_one.roles, options, later).count == len(one)
    assert later.frames == columns.frames and later.calls == columns.calls

"""The synthetic bag generator, checked by reading its bags back with rosbags."""

from __future__ import annotations

from collections.abc import Callable
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import (
    AUDIO_DATA,
    AUDIO_DATA_STAMPED,
    AUDIO_INFO,
    AUDIO_MSGDEFS,
    CANONICAL_MD5,
    typestore_with_audio,
)
from contact_viewer.errors import ParameterError
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag, write_demo_bags
from contact_viewer.synthetic.scene import SceneRenderer, render_frame, to_mono8
from contact_viewer.synthetic.sounds import background_noise, contact_sound
from contact_viewer.synthetic.spec import (
    AUDIO_INFO_TOPIC,
    AUDIO_TOPIC,
    COMPRESSED_IMAGE_TOPIC,
    IMAGE_TOPIC,
    WRENCH_TOPIC,
)

MakeBag = Callable[..., BagTruth]
#: A short bag for tests that only look at one aspect.
SHORT: dict[str, Any] = {"duration_s": 1.0, "contacts": ((0.3, 0.7),)}


def read_all(path: Path) -> list[tuple[str, int, Any]]:
    """(topic, receive time ns, decoded message) of every message, in bag order."""
    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        return [
            (conn.topic, t_ns, reader.deserialize(raw, conn.msgtype))
            for conn, t_ns, raw in reader.messages()
        ]


def read_audio(truth: BagTruth) -> npt.NDArray[np.float32]:
    """The decoded waveform, (n, channels) float32 full scale."""
    chunks = []
    with AnyReader([truth.path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == AUDIO_TOPIC]
        for conn, _, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            chunks.append(np.asarray(getattr(msg, "audio", msg).data, dtype=np.uint8))
    raw_bytes = np.concatenate(chunks)
    if truth.audio_format == "S16LE":
        y = raw_bytes.view("<i2").astype(np.float32) / 32768.0
    else:
        y = raw_bytes.view("<f4").astype(np.float32)
    return y.reshape(-1, truth.channels)


def topic_messages(path: Path, topic: str) -> list[tuple[int, Any]]:
    """(receive time ns, decoded message) of one topic."""
    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [
            (t_ns, reader.deserialize(raw, conn.msgtype))
            for conn, t_ns, raw in reader.messages(connections=conns)
        ]


def rms(y: npt.NDArray[np.floating[Any]]) -> float:
    return float(np.sqrt(np.mean(np.square(y, dtype=np.float64))))


def decode_image(msg: Any) -> npt.NDArray[Any]:
    """Pixels of a sensor_msgs Image or CompressedImage message."""
    if hasattr(msg, "format"):
        return np.asarray(Image.open(BytesIO(bytes(msg.data))))
    data = np.asarray(msg.data, dtype=np.uint8)
    if msg.encoding == "mono16":
        return data.view("<u2").reshape(msg.height, msg.width)
    channels = msg.step // msg.width
    return (
        data.reshape(msg.height, msg.width, channels)
        if channels > 1
        else data.reshape(msg.height, msg.width)
    )


# --- message definitions ----------------------------------------------------------------


@pytest.mark.parametrize("name", [AUDIO_DATA, AUDIO_DATA_STAMPED, AUDIO_INFO])
def test_ros1_md5_matches_real_recordings(name: str) -> None:
    _, md5 = typestore_with_audio(1).generate_msgdef(name)
    assert md5 == CANONICAL_MD5[name]


def test_ros2_typestore_knows_audio_types() -> None:
    store = typestore_with_audio(2)
    assert set(AUDIO_MSGDEFS) <= set(store.types)
    msg = store.types[AUDIO_INFO](
        channels=2, sample_rate=44100, sample_format="F32LE", bitrate=0, coding_format="wave"
    )
    raw = store.serialize_cdr(msg, AUDIO_INFO)
    decoded: Any = store.deserialize_cdr(raw, AUDIO_INFO)
    assert decoded.sample_rate == 44100


def test_typestore_rejects_unknown_ros_version() -> None:
    with pytest.raises(ParameterError, match="ros_version=3 is out of range: must be 1 or 2"):
        typestore_with_audio(3)


def test_bag_connections_carry_canonical_md5(ros1_bag: BagTruth) -> None:
    with AnyReader([ros1_bag.path]) as reader:
        digests = {c.msgtype: c.digest for c in reader.connections}
    assert digests[AUDIO_DATA] == CANONICAL_MD5[AUDIO_DATA]
    assert digests[AUDIO_INFO] == CANONICAL_MD5[AUDIO_INFO]


# --- structure and time -----------------------------------------------------------------


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag", "stereo_f32_bag"])
def test_topics_counts_and_time_order(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    with AnyReader([truth.path], default_typestore=typestore_with_audio(2)) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        times = [t for _, t, _ in reader.messages()]
    assert types == truth.topics
    assert counts[AUDIO_TOPIC] == truth.n_audio_messages
    assert counts[WRENCH_TOPIC] == truth.n_wrench == 3750  # 15 s at 250 Hz
    image_topic = truth.image_topic
    assert image_topic is not None
    assert counts[image_topic] == truth.image_times_ns.size == 450  # 15 s at 30 Hz
    assert (AUDIO_INFO_TOPIC in types) == truth.spec.audio_info
    assert times == sorted(times)
    assert times[0] == truth.start_ns == truth.spec.start_ns
    assert times[-1] == truth.end_ns < truth.start_ns + 15 * 10**9


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag", "stereo_f32_bag"])
def test_audio_sample_count_and_duration(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    audio = read_audio(truth)
    assert audio.shape == (truth.n_audio_samples, truth.channels)
    assert truth.n_audio_samples == truth.n_audio_messages * truth.spec.samples_per_message
    # The audio covers the bag to within one message.
    span_s = (truth.end_ns - truth.audio_t0_ns) / 1e9
    msg_s = truth.spec.samples_per_message / truth.sample_rate
    assert abs(truth.n_audio_samples / truth.sample_rate - span_s) < 2 * msg_s


def test_audio_receive_times_follow_sample_count(ros1_bag: BagTruth, make_bag: MakeBag) -> None:
    """A message is received when its buffer is full: at the end of its buffer."""
    audio_t = [t for t, _ in topic_messages(ros1_bag.path, AUDIO_TOPIC)]
    assert ros1_bag.audio_t0_ns == ros1_bag.start_ns + 5_000_000
    k = np.arange(len(audio_t))
    expected = ros1_bag.audio_t0_ns + np.round((k + 1) * 1024 * 1e9 / 22050).astype(np.int64)
    np.testing.assert_array_equal(audio_t, expected)
    # At the buffer's first sample instead, plus a transport latency.
    start = make_bag(audio_receive="start", audio_latency_ns=2_000_000, **SHORT)
    start_t = np.array([t for t, _ in topic_messages(start.path, AUDIO_TOPIC)])
    k = np.arange(start_t.size)
    np.testing.assert_array_equal(
        start_t, start.audio_t0_ns + 2_000_000 + np.round(k * 1024 * 1e9 / 22050).astype(np.int64))


def test_audio_info_precedes_audio_and_matches(
    stereo_f32_bag: BagTruth, mcap_bag: BagTruth
) -> None:
    with AnyReader([mcap_bag.path]) as reader:
        conn, t_ns, raw = next(reader.messages())
        info: Any = reader.deserialize(raw, conn.msgtype)
    assert conn.topic == AUDIO_INFO_TOPIC
    assert t_ns == mcap_bag.start_ns < mcap_bag.audio_t0_ns
    assert (info.channels, info.sample_rate, info.sample_format) == (1, 22050, "S16LE")
    assert AUDIO_INFO_TOPIC not in stereo_f32_bag.topics


def test_bursty_receive_times(stereo_f32_bag: BagTruth) -> None:
    audio_t = np.array([t for t, _ in topic_messages(stereo_f32_bag.path, AUDIO_TOPIC)])
    gaps = np.diff(audio_t)
    msg_ns = 1024 / 44100 * 1e9
    assert np.mean(gaps < 10_000) > 0.8  # most messages arrive microseconds apart
    assert np.all(gaps[7::8] > 5 * msg_ns)  # then a gap of a whole burst
    assert audio_t[0] == stereo_f32_bag.audio_t0_ns + round(msg_ns)  # its buffer's end


def test_image_times_match_truth(ros1_bag: BagTruth) -> None:
    image_t = [t for t, _ in topic_messages(ros1_bag.path, IMAGE_TOPIC)]
    np.testing.assert_array_equal(image_t, ros1_bag.image_times_ns)
    assert np.allclose(np.diff(ros1_bag.image_times_ns), 1e9 / 30, atol=1)


def test_header_offset_and_stamped_audio(make_bag: MakeBag) -> None:
    offset = 250_000_000
    truth = make_bag(audio_stamped=True, header_offset_ns=offset, **SHORT)
    assert truth.topics[AUDIO_TOPIC] == AUDIO_DATA_STAMPED
    checked = 0
    n_audio = 0
    for topic, t_ns, msg in read_all(truth.path):
        if topic == AUDIO_INFO_TOPIC:
            continue
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        if topic == AUDIO_TOPIC:  # audio_capture stamps the buffer's first sample
            first_sample = truth.audio_t0_ns + round(n_audio * 1024 * 1e9 / 22050)
            assert stamp == first_sample - offset
            n_audio += 1
        else:
            assert stamp == t_ns - offset, topic
        checked += 1
    assert checked > 100 and n_audio == truth.n_audio_messages
    assert read_audio(truth).shape == (truth.n_audio_samples, 1)


def test_wrench_unstamped_and_force_rises_in_contact(make_bag: MakeBag) -> None:
    truth = make_bag(
        wrench_stamped=False, image_encoding=None, duration_s=3.0, contacts=((1.0, 2.0),)
    )
    assert truth.topics[WRENCH_TOPIC] == "geometry_msgs/msg/Wrench"
    assert truth.image_topic is None
    assert truth.first_image is None
    rows = [(t, m.force.z) for t, m in topic_messages(truth.path, WRENCH_TOPIC)]
    t_s = (np.array([r[0] for r in rows]) - truth.start_ns) / 1e9
    fz = np.array([r[1] for r in rows])
    assert fz[(t_s > 1.3) & (t_s < 1.7)].mean() > fz[(t_s < 0.8) | (t_s > 2.2)].mean() + 1.0


def test_lz4_bag_reads_back(make_bag: MakeBag) -> None:
    truth = make_bag(compression="lz4", **SHORT)
    assert read_audio(truth).shape == (truth.n_audio_samples, 1)


def test_no_extra_topics_gives_audio_first(make_bag: MakeBag) -> None:
    truth = make_bag(audio_info=False, wrench=False, image_encoding=None, **SHORT)
    assert set(truth.topics) == {AUDIO_TOPIC}
    # The first message is received at the bag's start, when its buffer is full.
    assert topic_messages(truth.path, AUDIO_TOPIC)[0][0] == truth.start_ns
    assert truth.audio_t0_ns == truth.start_ns - round(1024 * 1e9 / 22050)


# --- pictures -----------------------------------------------------------------------------


def test_raw_image_equals_first_frame(ros1_bag: BagTruth) -> None:
    first = topic_messages(ros1_bag.path, IMAGE_TOPIC)[0][1]
    assert (first.encoding, first.width, first.height) == ("rgb8", 160, 120)
    assert ros1_bag.first_image is not None
    np.testing.assert_array_equal(decode_image(first), ros1_bag.first_image)


def test_jpeg_image_close_to_first_frame(mcap_bag: BagTruth) -> None:
    first = topic_messages(mcap_bag.path, COMPRESSED_IMAGE_TOPIC)[0][1]
    assert first.format == "rgb8; jpeg compressed bgr8"
    assert mcap_bag.first_image is not None
    diff = np.abs(decode_image(first).astype(int) - mcap_bag.first_image.astype(int))
    assert diff.mean() < 6


@pytest.mark.parametrize("encoding", ["bgr8", "rgba8", "bgra8", "mono8", "mono16", "png"])
def test_image_encodings_decode_to_first_frame(make_bag: MakeBag, encoding: str) -> None:
    truth = make_bag(image_encoding=encoding, wrench=False, **SHORT)
    topic = truth.image_topic
    assert topic is not None
    first = topic_messages(truth.path, topic)[0][1]
    pixels = decode_image(first)
    rgb = truth.first_image
    assert rgb is not None
    expected = {
        "bgr8": rgb[..., ::-1],
        "rgba8": np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]),
        "bgra8": np.dstack([rgb[..., ::-1], np.full(rgb.shape[:2], 255, np.uint8)]),
        "mono8": to_mono8(rgb),
        "mono16": to_mono8(rgb).astype(np.uint16) * 257,
        "png": rgb,
    }[encoding]
    np.testing.assert_array_equal(pixels, expected)
    if encoding == "png":
        assert first.format == "rgb8; png compressed"


def test_object_grows_with_contact_level() -> None:
    rng = np.random.default_rng(0)
    for label in ("leaf", "twig", "trunk"):
        renderer = SceneRenderer(label, 160, 120, seed=1)
        far = renderer.render(0.0, 0.0, np.random.default_rng(1)).astype(int)
        near = renderer.render(1.0, 0.0, np.random.default_rng(1)).astype(int)
        changed = np.mean(np.any(far != near, axis=-1))
        assert changed > 0.03, label
    frame = render_frame("trunk", 0.5, 1.0, 64, 48, rng)
    assert frame.shape == (48, 64, 3)
    assert frame.dtype == np.uint8


# --- sounds -------------------------------------------------------------------------------


def _outside_mask(truth: BagTruth, margin: int) -> npt.NDArray[np.bool_]:
    outside = np.ones(truth.n_audio_samples, dtype=bool)
    for i0, i1 in truth.contact_samples:
        outside[max(0, i0 - margin) : i1 + margin] = False
    return outside


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag", "stereo_f32_bag"])
def test_contact_much_louder_than_noise(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    mono = read_audio(truth).mean(axis=1)
    margin = truth.sample_rate // 20  # 50 ms
    noise = rms(mono[_outside_mask(truth, margin)])
    assert len(truth.contact_samples) == 2
    for i0, i1 in truth.contact_samples:
        assert rms(mono[i0 + margin : i1 - margin]) > 8 * noise


def test_planted_samples_match_contact_times(ros1_bag: BagTruth) -> None:
    sr = ros1_bag.sample_rate
    for (start_s, end_s), (i0, i1) in zip(
        ros1_bag.spec.contacts, ros1_bag.contact_samples, strict=True
    ):
        offset_s = (ros1_bag.audio_t0_ns - ros1_bag.start_ns) / 1e9
        assert i0 == round((start_s - offset_s) * sr)
        assert i1 == round((end_s - offset_s) * sr)
    for (s, e), (s_true, e_true) in zip(ros1_bag.contacts_s, ros1_bag.spec.contacts, strict=True):
        assert abs(s - s_true) < 1 / sr and abs(e - e_true) < 1 / sr


@pytest.mark.parametrize("fixture", ["ros1_bag", "stereo_f32_bag"])
def test_boundaries_found_by_envelope_within_20ms(
    fixture: str, request: pytest.FixtureRequest
) -> None:
    """The authors' envelope (RMS 512/128, 20 ms average, 15 % threshold) finds the edges."""
    truth: BagTruth = request.getfixturevalue(fixture)
    mono = read_audio(truth).mean(axis=1).astype(np.float64)
    sr, frame, hop = truth.sample_rate, 512, 128
    padded = np.pad(mono, frame // 2)
    starts = np.arange(0, mono.size, hop)
    power = np.cumsum(np.concatenate([[0.0], padded**2]))
    env = np.sqrt((power[starts + frame] - power[starts]) / frame)
    env = np.interp(np.arange(mono.size), starts, env)
    width = int(0.02 * sr)
    env = np.convolve(env, np.ones(width) / width, mode="same")
    lo, hi = np.percentile(env, [10, 90])
    above = env > lo + (hi - lo) * 0.15
    edges = np.flatnonzero(np.diff(above.astype(int)))
    assert edges.size == 2 * len(truth.contact_samples)
    planted = np.array(truth.contact_samples).reshape(-1)
    assert np.max(np.abs(edges - planted)) / sr < 0.02


def test_probe_and_robot_noise_differ_in_spectrum() -> None:
    sr, n = 22050, 22050 * 4
    spectra = {}
    for embodiment in ("probe", "robot"):
        y = background_noise(n, sr, embodiment=embodiment, rng=np.random.default_rng(0))
        assert y.dtype == np.float32 and y.shape == (n,)
        spectra[embodiment] = np.abs(np.fft.rfft(y)) ** 2
    f = np.fft.rfftfreq(n, 1 / sr)

    def frac(power: npt.NDArray[np.float64], lo: float, hi: float) -> float:
        return float(power[(f >= lo) & (f < hi)].sum() / power.sum())

    probe, robot = spectra["probe"], spectra["robot"]
    assert frac(probe, 49, 51) > 0.2  # mains hum dominates the probe
    assert frac(robot, 49, 51) < 0.02
    assert frac(robot, 178, 182) > 0.05  # motor whine fundamental
    assert frac(robot, 20, 120) > 5 * frac(probe, 20, 120) - frac(probe, 49, 51) * 5
    assert robot.sum() > 5 * probe.sum()  # robot noise is louder


def test_contact_timbres_are_distinguishable() -> None:
    sr, n = 22050, 22050 * 2
    f = np.fft.rfftfreq(n, 1 / sr)
    centroid = {}
    for label in ("leaf", "twig", "trunk"):
        y = contact_sound(label, n, sr, np.random.default_rng(0))
        assert y.shape == (n,) and np.abs(y).max() < 0.96
        assert y[0] == 0.0 and abs(y[-1]) < 1e-3
        power = np.abs(np.fft.rfft(y)) ** 2
        centroid[label] = float((power * f).sum() / power.sum())
    assert centroid["trunk"] < 500 < centroid["twig"] < 3500 < centroid["leaf"]


def test_same_seed_same_bag(make_bag: MakeBag) -> None:
    a, b = make_bag(**SHORT), make_bag(**SHORT)
    np.testing.assert_array_equal(read_audio(a), read_audio(b))
    assert a.first_image is not None and b.first_image is not None
    np.testing.assert_array_equal(a.first_image, b.first_image)
    c = make_bag(seed=1, **SHORT)
    assert not np.array_equal(read_audio(a), read_audio(c))


# --- errors and demo ----------------------------------------------------------------------


def test_write_bag_refuses_to_overwrite_and_checks_suffix(
    ros1_bag: BagTruth, tmp_path: Path
) -> None:
    with pytest.raises(FileExistsError):
        write_bag(ros1_bag.path, ros1_bag.spec)
    with pytest.raises(ValueError, match=r"\.bag"):
        write_bag(tmp_path / "x.mcap", BagSpec(**SHORT))


def test_demo_bags(tmp_path: Path) -> None:
    truths = write_demo_bags(tmp_path, probe=2, robot=1, duration_s=8.0, width=64, height=48)
    names = [t.path.name for t in truths]
    assert names == ["demo_probe_leaf1.bag", "demo_probe_twig1.bag", "demo_robot_leaf1.bag"]
    assert (tmp_path / "humming.wav").exists() and (tmp_path / "robo_humming.wav").exists()
    robot = truths[2]
    assert (robot.sample_rate, robot.channels, robot.audio_format) == (44100, 2, "F32LE")
    assert robot.spec.embodiment == "robot"
    assert all(t.contacts_s for t in truths)
    with pytest.raises(FileExistsError):
        write_demo_bags(tmp_path, probe=1, duration_s=8.0, width=64, height=48)
    again = write_demo_bags(tmp_path, probe=1, duration_s=8.0, width=64, height=48, overwrite=True)
    assert again[0].contacts_s == truths[0].contacts_s

"""Bags written as the recorders in the field write them (contact_viewer.synthetic.recorders),
read back with rosbags' own AnyReader and deserialize, not the project's reader: the message
types and their embedded definitions, the per-message sample counts, what the stamps and
receive times mark, the samples against the planted waveform (the click at its sample), and
sounddevice_ros's AudioInfo with every block."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import (
    FOXGLOVE_RAW_AUDIO,
    NAOQI_AUDIO_BUFFER,
    SOUNDDEVICE_AUDIO_DATA,
    SOUNDDEVICE_AUDIO_INFO,
    msg_text,
)
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag
from contact_viewer.synthetic.bag import FLASH_CLICK_PEAK
from contact_viewer.synthetic.recorders import MIC_BLOCK, RECORDERS, mic_block_text
from contact_viewer.synthetic.spec import WRENCH_TOPIC, samples_ns

NEW_RECORDERS = ("sounddevice_ros", "foxglove_raw_audio", "naoqi", "generic")
#: A short bag with a click and a white frame at 0.6 s and one contact.
SHORT: dict[str, Any] = {"duration_s": 2.0, "contacts": ((0.9, 1.6),), "flashes_s": (0.6,),
                         "width": 32, "height": 24, "fps": 10.0}
LATENCY_NS = 3_000_000
JITTER_NS = 2_000_000
OFFSET_NS = 40_000

#: What each recorder's audio message holds: (samples field, numpy dtype).
SAMPLES: dict[str, tuple[str, str]] = {
    "sounddevice_ros": ("data", "<f4"), "foxglove_raw_audio": ("data", "<i2"),
    "naoqi": ("data", "<i2"), "generic": ("samples", "<i2"),
}
#: The audio topics and types the real nodes publish.
EXPECTED_AUDIO = {
    "sounddevice_ros": ("/audio", SOUNDDEVICE_AUDIO_DATA),
    "foxglove_raw_audio": ("/audio", FOXGLOVE_RAW_AUDIO),
    "naoqi": ("/naoqi_driver/audio", NAOQI_AUDIO_BUFFER),
    "generic": ("/contact_mic/block", MIC_BLOCK),
}


def write(tmp_path: Path, recorder: str, ros_version: int, **fields: Any) -> BagTruth:
    spec = BagSpec.for_recorder(recorder, ros_version=ros_version, **{**SHORT, **fields})  # type: ignore[arg-type]
    name = f"{recorder}_leaf1" + (".bag" if ros_version == 1 else "")
    return write_bag(tmp_path / name, spec)


def read_topic(path: Path, topic: str) -> tuple[Any, list[tuple[int, Any]]]:
    """The connection of ``topic`` and its (receive time ns, decoded message) pairs, read with
    the definitions the bag embeds (no typestore of ours)."""
    with AnyReader([path]) as reader:
        (conn,) = [c for c in reader.connections if c.topic == topic]
        return conn, [(t, reader.deserialize(raw, conn.msgtype))
                      for _, t, raw in reader.messages(connections=[conn])]


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def ros1_md5(text: str, deps: dict[str, str]) -> str:
    """The ROS 1 md5 sum of a ``.msg`` text as genmsg computes it: comments and blank lines
    dropped, constants first, a nested type replaced by its own md5 sum."""
    constants, fields = [], []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        if "=" in rest:
            name, value = rest.split("=", 1)
            constants.append(f"{kind} {name.strip()}={value.strip()}")
        else:
            fields.append(f"{deps.get(kind, kind)} {rest.strip()}")
    return hashlib.md5("\n".join(constants + fields).encode()).hexdigest()


HEADER_MD5 = ros1_md5("uint32 seq\ntime stamp\nstring frame_id\n", {})


def test_the_header_md5_is_rosbags_and_ros_own() -> None:
    # The md5 sum every ROS 1 bag carries for std_msgs/Header.
    assert HEADER_MD5 == "2176decaecbce78abc3b96ef049fabed"


def test_the_shipped_definitions_are_the_packages_own() -> None:
    assert msg_text(SOUNDDEVICE_AUDIO_DATA, 1) == "Header header\nfloat32[] data"
    assert msg_text(SOUNDDEVICE_AUDIO_INFO, 2) == (
        "Header header\nint32 num_channels\nint32 sample_rate\nstring subtype")
    ros1, ros2 = (msg_text(FOXGLOVE_RAW_AUDIO, v) for v in (1, 2))
    assert "\ntime timestamp\n" in ros1 and "\nbuiltin_interfaces/Time timestamp\n" in ros2
    assert ros1.replace("time timestamp", "X").replace("foxglove_msgs/RawAudio", "Y") == (
        ros2.replace("builtin_interfaces/Time timestamp", "X")
        .replace("foxglove_msgs/msg/RawAudio", "Y"))
    assert "# Audio format. Only 'pcm-s16' is currently supported\nstring format\n" in ros1
    naoqi1, naoqi2 = (msg_text(NAOQI_AUDIO_BUFFER, v) for v in (1, 2))
    assert naoqi1.startswith("# timestanp the audio buffer\nHeader header\n")
    assert "uint8[] channelMap\n" in naoqi1 and "uint8[] channel_map\n" in naoqi2
    assert naoqi1.count("=") == naoqi2.count("=") == 10  # the CHANNEL_* constants


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("recorder", NEW_RECORDERS)
def test_each_recorder_embeds_its_own_definition(
        tmp_path: Path, recorder: str, ros_version: int) -> None:
    truth = write(tmp_path, recorder, ros_version)
    topic, msgtype = EXPECTED_AUDIO[recorder]
    info = RECORDERS[recorder]
    expected_topics = {topic: msgtype, WRENCH_TOPIC: "geometry_msgs/msg/WrenchStamped",
                       "/camera1/color/image_raw": "sensor_msgs/msg/Image"}
    if recorder == "sounddevice_ros":
        expected_topics["/audio_info"] = SOUNDDEVICE_AUDIO_INFO
    assert truth.topics == expected_topics and truth.audio_topic == topic
    assert truth.audio_info_topic == info.info_topic
    text = mic_block_text() if recorder == "generic" else msg_text(msgtype, ros_version)
    with AnyReader([truth.path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == expected_topics
        conn = conns[topic]
        definition = conn.msgdef.data
        # The verbatim text, comments included, then its dependencies' definitions.
        assert definition.startswith(text)
        if "Header header" in text:
            assert definition[len(text):].lstrip("\n").startswith(
                "=" * 80 + "\nMSG: std_msgs/Header\n# Standard metadata for higher-level")
        elif ros_version == 1:  # RawAudio: a ROS 1 time, no dependency
            assert definition == text
        if ros_version == 1:
            deps = {"Header": HEADER_MD5, "std_msgs/Header": HEADER_MD5}
            assert conn.digest == ros1_md5(text, deps)
        else:
            assert conn.digest.startswith("RIHS01_")
            assert "MSG: builtin_interfaces/Time\n" in definition


def expected_receive_ns(truth: BagTruth) -> npt.NDArray[np.int64]:
    """Block k received at its end plus the latency, plus a jitter in [0, JITTER_NS)."""
    k = np.arange(truth.n_audio_messages, dtype=np.int64)
    return np.asarray(truth.audio_t0_ns + samples_ns((k + 1) * truth.spec.samples_per_message,
                                                     truth.sample_rate) + LATENCY_NS)


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("recorder", NEW_RECORDERS)
def test_samples_stamps_and_receive_times_follow_the_recorder(
        tmp_path: Path, recorder: str, ros_version: int) -> None:
    fields = {"audio_latency_ns": LATENCY_NS, "audio_jitter_ns": JITTER_NS,
              "audio_header_offset_ns": OFFSET_NS}
    truth = write(tmp_path, recorder, ros_version, **fields)
    spec = truth.spec
    _, messages = read_topic(truth.path, truth.audio_topic)
    assert len(messages) == truth.n_audio_messages > 10
    receive = np.array([t for t, _ in messages], dtype=np.int64)
    jitter = receive - expected_receive_ns(truth)
    assert jitter.min() >= 0 and jitter.max() < JITTER_NS and np.unique(jitter).size > 1
    np.testing.assert_array_equal(receive, truth.audio_receive_ns)
    k = np.arange(len(messages), dtype=np.int64)
    first_sample = truth.audio_t0_ns + samples_ns(k * spec.samples_per_message, spec.sample_rate)
    np.testing.assert_array_equal(truth.block_first_sample_ns(), first_sample)
    if recorder == "foxglove_raw_audio":
        stamps = np.array([stamp_ns(m.timestamp) for _, m in messages])
    else:
        stamps = np.array([stamp_ns(m.header.stamp) for _, m in messages])
    if recorder in ("sounddevice_ros", "naoqi"):  # rospy / ros::Time::now() at publish
        assert truth.stamp_marks == "receive"
        np.testing.assert_array_equal(stamps, receive - OFFSET_NS)
    else:  # the block's first sample
        assert truth.stamp_marks == "first_sample"
        np.testing.assert_array_equal(stamps, first_sample - OFFSET_NS)
    assert truth.audio_stamps_ns is not None
    np.testing.assert_array_equal(stamps, truth.audio_stamps_ns)

    field, dtype = SAMPLES[recorder]
    blocks = [np.asarray(getattr(m, field)) for _, m in messages]
    if recorder == "foxglove_raw_audio":
        assert {(m.format, m.sample_rate, m.number_of_channels) for _, m in messages} == {
            ("pcm-s16", spec.sample_rate, spec.channels)}
        blocks = [b.view(dtype) for b in blocks]
    assert {b.dtype.str for b in blocks} == {dtype}
    assert {b.size for b in blocks} == {spec.samples_per_message * spec.channels}
    if recorder == "naoqi":
        channel_map = "channelMap" if ros_version == 1 else "channel_map"
        assert {(m.frequency, tuple(getattr(m, channel_map))) for _, m in messages} == {
            (48000, (0, 2, 1, 4))}
    if recorder == "generic":
        assert [m.seq for _, m in messages] == k.tolist()
    y = np.concatenate(blocks).reshape(-1, spec.channels)
    scale = 1.0 if dtype == "<f4" else 32768.0

    # The same waveform as an audio_common bag of the same audio carries.
    reference = write_bag(tmp_path / "reference.bag", BagSpec(
        **{**SHORT, **fields}, sample_rate=spec.sample_rate, channels=spec.channels,
        audio_format=spec.audio_format, samples_per_message=spec.samples_per_message,
        audio_info=False))
    _, ref_messages = read_topic(reference.path, "/audio")
    ref = np.concatenate([np.asarray(m.data) for _, m in ref_messages]).view(dtype)
    np.testing.assert_array_equal(y.reshape(-1), ref)
    # The click at its planted sample (a 0.8 full-scale onset), on every channel.
    (click,) = truth.flash_samples
    assert np.all(y[click] / scale - y[click - 1] / scale > 0.5 * FLASH_CLICK_PEAK)
    # The contact is louder than the rest.
    (start, end), = truth.contact_samples
    inside = np.sqrt(np.mean(np.square(y[start:end, 0] / scale)))
    outside = np.sqrt(np.mean(np.square(y[: start - 4000, 0] / scale)))
    assert inside > 2 * outside


@pytest.mark.parametrize("ros_version", [1, 2])
def test_sounddevice_publishes_an_audio_info_with_every_block(
        tmp_path: Path, ros_version: int) -> None:
    truth = write(tmp_path, "sounddevice_ros", ros_version, audio_latency_ns=LATENCY_NS,
                  audio_jitter_ns=JITTER_NS)
    assert (truth.sample_rate, truth.channels, truth.audio_format) == (44100, 2, "F32LE")
    assert truth.spec.samples_per_message == 1024
    _, infos = read_topic(truth.path, "/audio_info")
    _, audio = read_topic(truth.path, "/audio")
    assert len(infos) == len(audio) == truth.n_audio_messages
    assert {(m.num_channels, m.sample_rate, m.subtype) for _, m in infos} == {(2, 44100, "FLOAT")}
    assert [t for t, _ in infos] == [t for t, _ in audio]
    assert [stamp_ns(m.header.stamp) for _, m in infos] == [stamp_ns(m.header.stamp)
                                                            for _, m in audio]
    # In the file each info comes just before its block, as the node publishes them.
    with AnyReader([truth.path]) as reader:
        order = [c.topic for c, _, _ in reader.messages() if c.topic.startswith("/audio")]
    assert order == ["/audio_info", "/audio"] * truth.n_audio_messages
    # The first message of the bag is the first wrench, at start_ns.
    assert truth.start_ns == truth.spec.start_ns


def test_white_frame_and_force_are_planted_for_every_recorder(tmp_path: Path) -> None:
    truth = write(tmp_path, "naoqi", 1)
    _, images = read_topic(truth.path, "/camera1/color/image_raw")
    (frame,) = truth.flash_frames
    assert np.all(np.asarray(images[frame][1].data) == 255)
    _, wrenches = read_topic(truth.path, WRENCH_TOPIC)
    t_s = (np.array([t for t, _ in wrenches]) - truth.start_ns) / 1e9
    fz = np.array([m.wrench.force.z for _, m in wrenches])
    (start, end), = truth.contacts_s
    assert fz[(t_s > start + 0.2) & (t_s < end - 0.2)].min() > 1.0 > fz[t_s < start - 0.1].max()


@pytest.mark.parametrize(
    ("recorder", "fields", "message"),
    [
        ("sounddevice_ros", {"audio_format": "S16LE"},
         "recorder='sounddevice_ros' writes float32 samples: audio_format='S16LE' must be 'F32LE'"),
        ("foxglove_raw_audio", {"audio_format": "F32LE"},
         "writes 16-bit PCM samples: audio_format='F32LE' must be 'S16LE'"),
        ("foxglove_raw_audio", {"audio_info": True}, "has no info topic"),
        ("naoqi", {"sample_rate": 44100}, "sample_rate=44100 must be 16000 or 48000"),
        ("naoqi", {"channels": 5}, "channels=5 must be 1 to 4"),
        ("generic", {"audio_stamped": True}, "audio_stamped is for audio_common only"),
        ("sounddevice_ros", {"audio_receive": "start"}, "audio_receive must be 'end'"),
        ("sounddevice_ros", {"audio_jitter_ns": 30_000_000}, "audio_jitter_ns=30000000"),
    ],
)
def test_a_spec_the_recorder_cannot_write_is_refused(
        recorder: str, fields: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match="invalid BagSpec: .*" + message.replace("(", r"\(")):
        BagSpec.for_recorder(recorder, **fields)  # type: ignore[arg-type]


def test_a_plain_spec_names_the_factory() -> None:
    with pytest.raises(ValueError, match=r"BagSpec.for_recorder\('sounddevice_ros'\) sets"):
        BagSpec(recorder="sounddevice_ros")
    with pytest.raises(ValueError, match="recorder='wav' must be one of"):
        BagSpec.for_recorder("wav")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no field"):
        BagSpec.for_recorder("naoqi", rate=48000)

"""Small bags written the way the field's audio recorders write them, for the reader's tests.

Each bag holds the recorder's audio topic (its packages' own message definitions, copied as
text from their ``.msg`` files), its info topic where the recorder has one, and a 30 fps
camera whose frame nearest ``flash_s`` is all white while the audio has a click there.
Stamps as the recorders set them:

* ``sounddevice_ros``: ``AudioInfo`` then ``AudioData`` per block, both stamped
  ``rospy.Time.now()`` at publish: the block's end plus latency = the receive time.
* ``foxglove_raw_audio``: ``timestamp`` = the block's first sample; PCM s16.
* ``naoqi``: ``header.stamp = ros::Time::now()`` when the buffer arrives (its end).
* ``generic``: ``lab_msgs/MicBlock`` (header, ``int32 seq``, ``int16[] samples``), stamped
  with the block's first sample; no rate or channels in it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from contact_viewer.synthetic.sounds import background_noise, contact_sound
from contact_viewer.units import NS_PER_S

#: The packages' definitions (firephinx/sounddevice_ros msg/, foxglove-sdk
#: ros/src/foxglove_msgs/ros{1,2}/, ros-naoqi/naoqi_bridge_msgs msg/; comments cut).
MSGS: dict[str, dict[int, str]] = {
    "sounddevice_ros/msg/AudioData": {v: "Header header\nfloat32[] data" for v in (1, 2)},
    "sounddevice_ros/msg/AudioInfo": {v: "Header header\nint32 num_channels\nint32 sample_rate"
                                          "\nstring subtype" for v in (1, 2)},
    "foxglove_msgs/msg/RawAudio": {
        v: f"{t} timestamp\nuint8[] data\nstring format\nuint32 sample_rate\n"
           "uint32 number_of_channels"
        for v, t in ((1, "time"), (2, "builtin_interfaces/Time"))},
    "naoqi_bridge_msgs/msg/AudioBuffer": {
        v: f"{h} header\nuint16 frequency\nuint8 CHANNEL_FRONT_LEFT=0\nuint8[] {m}\nint16[] data"
        for v, h, m in ((1, "Header", "channelMap"), (2, "std_msgs/Header", "channel_map"))},
    "lab_msgs/msg/MicBlock": {v: "std_msgs/Header header\nint32 seq\nint16[] samples"
                              for v in (1, 2)},
}
AUDIO_TYPE = {"sounddevice_ros": "sounddevice_ros/msg/AudioData",
              "foxglove_raw_audio": "foxglove_msgs/msg/RawAudio",
              "naoqi": "naoqi_bridge_msgs/msg/AudioBuffer", "generic": "lab_msgs/msg/MicBlock"}
CAMERA = "/camera1/color/image_raw"
START_NS = 1_700_000_000 * NS_PER_S
LATENCY_NS = 2_000_000
AUDIO_T0_NS = START_NS + 5_000_000  # sample 0
IMAGE_T0_NS = START_NS + 10_000_000


@dataclass(frozen=True)
class RecorderBag:
    """What was written: the bag, the planted contacts (s from the bag's first message),
    the click's sample, the flash frame's time (ns), the audio format."""

    path: Path
    recorder: str
    start_ns: int
    contacts_s: tuple[tuple[float, float], ...]
    click_sample: int
    flash_ns: int
    sample_rate: int
    channels: int


def _ns(n: int, rate: int) -> int:
    return (2 * n * NS_PER_S + rate) // (2 * rate)


def _waveform(n: int, rate: int, channels: int, contacts: tuple[tuple[int, int], ...],
              click: int) -> npt.NDArray[np.float64]:
    rng = np.random.default_rng(7)
    y = np.stack([background_noise(n, rate, embodiment="probe", rng=rng)
                  for _ in range(channels)], axis=1)
    for i0, i1 in contacts:
        y[i0:i1] += 0.3 * contact_sound("twig", i1 - i0, rate, rng)[:, None]  # under the click
    y[click : click + 8] += 0.8
    return np.asarray(np.clip(y, -1.0, 1.0))


def write_recorder_bag(path: Path, recorder: str, *, ros_version: int = 1,
                       sample_rate: int = 44100, channels: int = 2, block: int = 1024,
                       duration_s: float = 6.0, contacts_s: tuple[tuple[float, float], ...] = (
                           (1.5, 2.5), (4.0, 5.0)), flash_s: float = 3.2,
                       rate_change_block: int | None = None, topic: str = "/audio",
                       extra_audio_topic: str | None = None, foxglove_format: str = "pcm-s16"
                       ) -> RecorderBag:
    """Write ``recorder``'s bag (ROS 1 ``.bag`` or ROS 2 mcap folder) at ``path``."""
    store = get_typestore(Stores.ROS1_NOETIC if ros_version == 1 else Stores.ROS2_HUMBLE)
    for name, texts in MSGS.items():
        store.register(get_types_from_msg(texts[ros_version], name))
    t = store.types
    serialize = store.serialize_ros1 if ros_version == 1 else store.serialize_cdr

    def header(stamp_ns: int, seq: int = 0) -> Any:
        stamp = t["builtin_interfaces/msg/Time"](sec=stamp_ns // NS_PER_S,
                                                 nanosec=stamp_ns % NS_PER_S)
        if ros_version == 1:
            return t["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id="mic")
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id="mic")

    n_blocks = int(duration_s * sample_rate) // block
    n = n_blocks * block
    planted = tuple((round((s * NS_PER_S + START_NS - AUDIO_T0_NS) * sample_rate / NS_PER_S),
                     round((e * NS_PER_S + START_NS - AUDIO_T0_NS) * sample_rate / NS_PER_S))
                    for s, e in contacts_s)
    click = round((flash_s * NS_PER_S + START_NS - AUDIO_T0_NS) * sample_rate / NS_PER_S)
    y = _waveform(n, sample_rate, channels, planted, click)
    msgs: list[tuple[int, str, str, Any]] = []  # (time, topic, type, message)
    audio_type = AUDIO_TYPE[recorder]
    for k in range(n_blocks):
        first = AUDIO_T0_NS + _ns(k * block, sample_rate)
        recv = AUDIO_T0_NS + _ns((k + 1) * block, sample_rate) + LATENCY_NS
        part = y[k * block : (k + 1) * block]
        s16 = np.clip(np.round(part * 32767), -32768, 32767).astype("<i2").reshape(-1)
        rate = sample_rate if rate_change_block is None or k < rate_change_block else 48000
        if recorder == "sounddevice_ros":
            msgs.append((recv - 1000, topic + "_info", "sounddevice_ros/msg/AudioInfo",
                         t["sounddevice_ros/msg/AudioInfo"](
                             header=header(recv - 1000, k), num_channels=channels,
                             sample_rate=rate, subtype="PCM_24")))
            msg = t[audio_type](header=header(recv, k),
                                data=part.astype(np.float32).reshape(-1))
        elif recorder == "foxglove_raw_audio":
            msg = t[audio_type](
                timestamp=t["builtin_interfaces/msg/Time"](sec=first // NS_PER_S,
                                                          nanosec=first % NS_PER_S),
                data=s16.view(np.uint8), format=foxglove_format, sample_rate=rate,
                number_of_channels=channels)
        elif recorder == "naoqi":
            fields = {"channelMap" if ros_version == 1 else "channel_map":
                      np.arange(channels, dtype=np.uint8)}
            msg = t[audio_type](header=header(recv, k), frequency=rate, data=s16, **fields)
        else:
            msg = t[audio_type](header=header(first, k), seq=k, samples=s16)
        msgs.append((recv, topic, audio_type, msg))
        if extra_audio_topic is not None:
            msgs.append((recv + 500, extra_audio_topic, audio_type, msg))
    image_ns = [IMAGE_T0_NS + round(k * NS_PER_S / 30) for k in range(int(duration_s * 30) - 1)]
    flash_ns = min(image_ns, key=lambda v: abs(v - (START_NS + round(flash_s * NS_PER_S))))
    for k, t_ns in enumerate(image_ns):
        level = 255 if t_ns == flash_ns else 40 + k % 7
        msgs.append((t_ns, CAMERA, "sensor_msgs/msg/Image", t["sensor_msgs/msg/Image"](
            header=header(t_ns, k), height=6, width=8, encoding="mono8", is_bigendian=0,
            step=8, data=np.full(48, level, np.uint8))))
    msgs.sort(key=lambda m: m[0])
    writer: Any = (Writer1(path) if ros_version == 1
                   else Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP))
    with writer:
        conns: dict[str, Any] = {}
        for t_ns, name, msgtype, msg in msgs:
            if name not in conns:
                conns[name] = writer.add_connection(name, msgtype, typestore=store)
            writer.write(conns[name], t_ns, serialize(msg, msgtype))
    start = msgs[0][0]
    return RecorderBag(path, recorder, start, tuple(
        ((AUDIO_T0_NS - start) / NS_PER_S + i0 / sample_rate,
         (AUDIO_T0_NS - start) / NS_PER_S + i1 / sample_rate) for i0, i1 in planted),
        click, flash_ns, sample_rate, channels)

"""The audio recorders a synthetic bag can imitate: their topics, message types, block sizes,
sample codings and what their stamps mark.

============================  =====================================  =======================
``BagSpec.recorder``          audio topic: message type               info
============================  =====================================  =======================
``"audio_common"``            ``/audio``: ``audio_common_msgs/        ``/audio_info``
                              AudioData`` (or ``AudioDataStamped``)   (AudioInfo, once)
``"sounddevice_ros"``         ``/audio``: ``sounddevice_ros/          ``/audio_info``
                              AudioData`` (``float32[] data``)        (AudioInfo, EVERY block)
``"foxglove_raw_audio"``      ``/audio``: ``foxglove_msgs/RawAudio``  in every message
                              (``uint8[] data``, ``"pcm-s16"``)
``"naoqi"``                   ``/naoqi_driver/audio``:                in every message
                              ``naoqi_bridge_msgs/AudioBuffer``       (``frequency``, channel
                              (``int16[] data``)                      map)
``"generic"``                 ``/contact_mic/block``: ``mic_lab_msgs/ none: the reader is
                              MicBlock`` (``int16[] samples``)        told rate and channels
============================  =====================================  =======================

Stamps and receive times (all on the bag clock, ns; block ``k`` holds samples
``k * n`` to ``(k + 1) * n - 1`` of ``n = samples_per_message`` frames; its *end* is
``audio_t0_ns + samples_ns((k + 1) * n, rate)``, its *first sample*
``audio_t0_ns + samples_ns(k * n, rate)``; ``latency`` is ``audio_latency_ns`` plus block ``k``'s
jitter, uniform in [0, ``audio_jitter_ns``) from the spec's seed; ``offset`` is
``audio_header_offset_ns``, default ``header_offset_ns``):

* ``audio_common``: unchanged (see :mod:`.bag`): received at the block's end + latency,
  ``AudioDataStamped`` stamped with its first sample - offset.
* ``sounddevice_ros`` (firephinx/sounddevice_ros, ``sounddevice_ros_publisher_node.py``): the
  sounddevice callback queues each block; the main loop takes it, publishes an AudioInfo then
  the AudioData, each stamped ``rospy.Time.now()``. So both header stamps are the receive time
  - offset, and the receive time is the block's end + latency (the queue). The AudioInfo is
  written just before its block, with the same receive time and stamp. float32 samples
  (``F32LE``), typically 44.1 kHz stereo; blocks of 1024 frames here (the node leaves the
  block size to PortAudio).
* ``foxglove_raw_audio`` (cmu-mfi/sounddevice_ros2): ``timestamp`` = the block's first sample -
  offset; received at the block's end + latency. ``pcm-s16`` only (16-bit little-endian,
  ``S16LE``); 4096-frame blocks, 44.1 kHz, 4 channels by default.
* ``naoqi`` (ros-naoqi/naoqi_driver ``src/event/audio.cpp``): ``header.stamp =
  ros::Time::now()`` when ALAudioDevice hands over a buffer, so the stamp is the receive
  time - offset, the block's end + latency. int16 (``S16LE``), ``frequency`` 16000 or 48000
  (the driver asks for 48000), 1-4 channels whose channel map is the first ones of the
  driver's ``[0, 2, 1, 4]``; 4096 frames a buffer by default (our choice).
* ``generic``: ``mic_lab_msgs/msg/MicBlock`` (``contact_viewer/synthetic/msg/mic_lab_msgs/
  MicBlock.msg``, our own: ``std_msgs/Header header``, ``int32 seq``, ``int16[] samples``), a
  lab's own message as the "any message with one numeric sample array" case: stamped with the
  block's first sample - offset, ``seq`` = ``k``, received at the block's end + latency;
  S16LE; no info topic (the reader is told ``--audio-rate`` / ``--audio-channels``). It is
  not in :func:`~contact_viewer.bag.msgdefs.typestore_with_audio`: only the bag knows it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any, Final, Literal, Protocol

import numpy as np
import numpy.typing as npt

from contact_viewer.bag.msgdefs import (
    AUDIO_DATA,
    AUDIO_DATA_STAMPED,
    AUDIO_INFO,
    FOXGLOVE_RAW_AUDIO,
    NAOQI_AUDIO_BUFFER,
    SOUNDDEVICE_AUDIO_DATA,
    SOUNDDEVICE_AUDIO_INFO,
)
from contact_viewer.units import NS_PER_S

__all__ = [
    "MIC_BLOCK",
    "NAOQI_CHANNEL_MAP",
    "RECORDERS",
    "Recorder",
    "RecorderInfo",
    "audio_message",
    "info_message",
    "mic_block_text",
    "recorder_problems",
]

#: The recorders a synthetic bag can imitate (``BagSpec.recorder``).
Recorder = Literal["audio_common", "sounddevice_ros", "foxglove_raw_audio", "naoqi", "generic"]

#: The generic recorder's own message type (see ``synthetic/msg/mic_lab_msgs/MicBlock.msg``).
MIC_BLOCK: Final = "mic_lab_msgs/msg/MicBlock"
#: The channel map naoqi_driver publishes (its first ``channels`` entries are written).
NAOQI_CHANNEL_MAP: Final = (0, 2, 1, 4)

#: What a stamp of an audio message marks: nothing (no header), the block's first sample, or
#: its publish time (= the receive time, the block's end plus latency).
StampMarks = Literal["none", "first_sample", "receive"]


class AudioSpec(Protocol):
    """The audio fields of a :class:`~contact_viewer.synthetic.spec.BagSpec` read here."""

    @property
    def recorder(self) -> str: ...
    @property
    def ros_version(self) -> int: ...
    @property
    def sample_rate(self) -> int: ...
    @property
    def channels(self) -> int: ...
    @property
    def audio_format(self) -> str: ...
    @property
    def audio_info(self) -> bool: ...
    @property
    def audio_stamped(self) -> bool: ...
    @property
    def audio_receive(self) -> str: ...


@dataclass(frozen=True)
class RecorderInfo:
    """One recorder's topics, types and conventions.

    Attributes:
        audio_topic: the topic of the audio messages.
        audio_type: their type (``pkg/msg/Name``).
        info_topic: the topic of the per-block or once-written info messages, or None.
        info_type: their type, or None.
        formats: the ``BagSpec.audio_format`` values it can write.
        stamp: what an audio message's stamp marks (``"none"``: no stamp).
        defaults: the ``BagSpec`` fields :meth:`BagSpec.for_recorder` sets (its typical
            recording: rate in Hz, channels, format, frames a block).
    """

    audio_topic: str
    audio_type: str
    info_topic: str | None
    info_type: str | None
    formats: tuple[str, ...]
    stamp: StampMarks
    defaults: dict[str, Any]


RECORDERS: Final[dict[str, RecorderInfo]] = {
    "audio_common": RecorderInfo(
        "/audio", AUDIO_DATA, "/audio_info", AUDIO_INFO, ("S16LE", "F32LE"), "none", {}),
    "sounddevice_ros": RecorderInfo(
        "/audio", SOUNDDEVICE_AUDIO_DATA, "/audio_info", SOUNDDEVICE_AUDIO_INFO, ("F32LE",),
        "receive",
        {"sample_rate": 44100, "channels": 2, "audio_format": "F32LE",
         "samples_per_message": 1024, "audio_info": True}),
    "foxglove_raw_audio": RecorderInfo(
        "/audio", FOXGLOVE_RAW_AUDIO, None, None, ("S16LE",), "first_sample",
        {"sample_rate": 44100, "channels": 4, "audio_format": "S16LE",
         "samples_per_message": 4096, "audio_info": False}),
    "naoqi": RecorderInfo(
        "/naoqi_driver/audio", NAOQI_AUDIO_BUFFER, None, None, ("S16LE",), "receive",
        {"sample_rate": 48000, "channels": 4, "audio_format": "S16LE",
         "samples_per_message": 4096, "audio_info": False}),
    "generic": RecorderInfo(
        "/contact_mic/block", MIC_BLOCK, None, None, ("S16LE",), "first_sample",
        {"sample_rate": 22050, "channels": 1, "audio_format": "S16LE",
         "samples_per_message": 1024, "audio_info": False}),
}


def mic_block_text() -> str:
    """The ``.msg`` text of :data:`MIC_BLOCK` (shipped in ``synthetic/msg/``)."""
    path = resources.files("contact_viewer.synthetic").joinpath("msg", "mic_lab_msgs", "MicBlock.msg")
    return path.read_text(encoding="utf-8")


def recorder_problems(spec: AudioSpec) -> list[str]:
    """What in ``spec`` its recorder cannot write, one sentence each (empty: nothing)."""
    info = RECORDERS.get(spec.recorder)
    if info is None:
        return [f"recorder={spec.recorder!r} must be one of {sorted(RECORDERS)}"]
    if spec.recorder == "audio_common":
        return []
    name = f"recorder={spec.recorder!r}"
    hint = f" (BagSpec.for_recorder({spec.recorder!r}) sets its defaults)"
    problems = []
    if spec.audio_format not in info.formats:
        coding = "float32 samples" if info.formats == ("F32LE",) else "16-bit PCM samples"
        problems.append(f"{name} writes {coding}: audio_format={spec.audio_format!r} must be "
                        f"{info.formats[0]!r}{hint}")
    if spec.audio_info and info.info_type is None:
        problems.append(f"{name} has no info topic: audio_info must be False{hint}")
    if spec.audio_stamped:
        problems.append(f"{name}: audio_stamped is for audio_common only")
    if spec.audio_receive != "end":
        problems.append(f"{name} publishes each block when it is full: audio_receive must be "
                        "'end'")
    if spec.recorder == "naoqi":
        if spec.sample_rate not in (16000, 48000):
            problems.append(f"{name}: sample_rate={spec.sample_rate} must be 16000 or 48000 "
                            "(ALAudioDevice's rates)")
        if not 1 <= spec.channels <= len(NAOQI_CHANNEL_MAP):
            problems.append(f"{name}: channels={spec.channels} must be 1 to "
                            f"{len(NAOQI_CHANNEL_MAP)}")
    return problems


#: ``header.frame_id`` of the audio messages: the real nodes leave it empty.
_FRAME_ID: Final = {"audio_common": "contact_mic", "generic": "contact_mic"}


def audio_message(
    spec: AudioSpec,
    types: Any,
    header: Callable[[int, int, str], Any],
    k: int,
    block: npt.NDArray[np.uint8],
    stamp_ns: int,
) -> Any:
    """Audio message ``k`` of ``spec.recorder``.

    Args:
        spec: what is written.
        types: the typestore's ``types`` (message classes by name).
        header: ``(seq, stamp_ns, frame_id) -> std_msgs/Header`` of the bag's ROS version.
        k: the message's index.
        block: its samples, interleaved little-endian bytes in ``spec.audio_format``.
        stamp_ns: its stamp (ns; unused for ``AudioData``).
    """
    recorder = spec.recorder
    frame_id = _FRAME_ID.get(recorder, "")
    if recorder == "audio_common":
        data = types[AUDIO_DATA](data=block)
        if spec.audio_stamped:
            return types[AUDIO_DATA_STAMPED](header=header(k, stamp_ns, frame_id), audio=data)
        return data
    if recorder == "sounddevice_ros":
        return types[SOUNDDEVICE_AUDIO_DATA](header=header(k, stamp_ns, frame_id),
                                             data=block.view("<f4"))
    if recorder == "foxglove_raw_audio":
        return types[FOXGLOVE_RAW_AUDIO](
            timestamp=types["builtin_interfaces/msg/Time"](sec=stamp_ns // NS_PER_S,
                                                           nanosec=stamp_ns % NS_PER_S),
            data=block, format="pcm-s16", sample_rate=spec.sample_rate,
            number_of_channels=spec.channels)
    if recorder == "naoqi":
        channel_map = np.asarray(NAOQI_CHANNEL_MAP[: spec.channels], dtype=np.uint8)
        field = "channelMap" if spec.ros_version == 1 else "channel_map"
        return types[NAOQI_AUDIO_BUFFER](header=header(k, stamp_ns, frame_id),
                                         frequency=spec.sample_rate, data=block.view("<i2"),
                                         **{field: channel_map})
    return types[MIC_BLOCK](header=header(k, stamp_ns, frame_id), seq=k,
                            samples=block.view("<i2"))


def info_message(
    spec: AudioSpec, types: Any, header: Callable[[int, int, str], Any], k: int, stamp_ns: int
) -> Any:
    """Info message ``k`` of ``spec.recorder`` (audio_common's AudioInfo, once; sounddevice's
    AudioInfo, with every block; ``subtype`` ``"FLOAT"``, the WAV the node would write)."""
    if spec.recorder == "sounddevice_ros":
        return types[SOUNDDEVICE_AUDIO_INFO](header=header(k, stamp_ns, ""),
                                             num_channels=spec.channels,
                                             sample_rate=spec.sample_rate, subtype="FLOAT")
    bits = 8 * (2 if spec.audio_format == "S16LE" else 4)
    return types[AUDIO_INFO](channels=spec.channels, sample_rate=spec.sample_rate,
                             sample_format=spec.audio_format,
                             bitrate=spec.sample_rate * spec.channels * bits,
                             coding_format="wave")

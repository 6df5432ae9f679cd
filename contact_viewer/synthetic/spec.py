"""What a synthetic bag is asked to hold (:class:`BagSpec`, validated on construction) and
what was planted in it (:class:`BagTruth`): the topics and message types, the classes' peak
forces, and the proximity and force profiles of the planted contacts.

:func:`~contact_viewer.synthetic.bag.write_bag` writes a bag from a spec and returns its
truth; its module docstring gives the time conventions (what ``start_ns``, ``audio_t0_ns``
and the contact times mean, and when each message is received).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.synthetic.recorders import RECORDERS, Recorder, recorder_problems
from contact_viewer.units import NS_PER_S

__all__ = [
    "AUDIO_INFO_TOPIC",
    "AUDIO_TOPIC",
    "COMPRESSED_IMAGE_TOPIC",
    "IMAGE_TOPIC",
    "WRENCH_TOPIC",
    "BagSpec",
    "BagTruth",
    "ImageEncoding",
    "contact_level",
    "force_level",
]

#: The topics written, and the message types of the camera and the force-torque sensor
#: (the audio types are in ``bag.msgdefs``).
AUDIO_TOPIC: Final = "/audio"
AUDIO_INFO_TOPIC: Final = "/audio_info"
IMAGE_TOPIC: Final = "/camera1/color/image_raw"
COMPRESSED_IMAGE_TOPIC: Final = "/camera1/color/image_raw/compressed"
WRENCH_TOPIC: Final = "/ft_sensor"

IMAGE_MSG: Final = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE_MSG: Final = "sensor_msgs/msg/CompressedImage"
WRENCH_STAMPED_MSG: Final = "geometry_msgs/msg/WrenchStamped"
WRENCH_MSG: Final = "geometry_msgs/msg/Wrench"

#: Peak extra force (N, along z) of each class when pressed.
PEAK_FORCE_N: Final[dict[str, float]] = {"leaf": 1.5, "twig": 4.0, "trunk": 12.0}

#: Image encodings: raw ``sensor_msgs/Image`` ones, or jpeg / png for ``CompressedImage``.
ImageEncoding = Literal["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "jpeg", "png"]
#: Raw ``sensor_msgs/Image`` encodings written.
RAW_ENCODINGS: Final = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16")
#: ``CompressedImage.format`` of each compressed encoding.
COMPRESSED_FORMATS: Final = {"jpeg": "rgb8; jpeg compressed bgr8", "png": "rgb8; png compressed"}
#: Bytes of one sample of each audio coding.
SAMPLE_BYTES: Final = {"S16LE": 2, "F32LE": 4}


def samples_ns(n: int | npt.NDArray[np.int64], rate: int) -> Any:
    """Duration of ``n`` samples at ``rate`` Hz in ns, rounded half up (integer arithmetic)."""
    return (2 * n * NS_PER_S + rate) // (2 * rate)


@dataclass(frozen=True)
class BagSpec:
    """What to put in a synthetic bag.

    Attributes:
        label: contact class, ``"leaf"``, ``"twig"`` or ``"trunk"``.
        contacts: planted contact intervals, (start, end) in seconds from the bag's first
            message, sorted and non-overlapping, inside (0, duration_s).
        duration_s: bag length in seconds.
        embodiment: ``"probe"`` or ``"robot"`` (selects the background noise).
        seed: seed of every random choice.
        ros_version: 1 writes a ROS 1 ``.bag`` file, 2 a ROS 2 bag folder with mcap storage.
        sample_rate: audio sample rate in Hz.
        channels: audio channels (interleaved in each message).
        audio_format: sample coding, ``"S16LE"`` or ``"F32LE"``.
        samples_per_message: audio samples a channel in each message.
        audio_info: write one ``/audio_info`` message at the start.
        audio_stamped: use ``AudioDataStamped`` instead of ``AudioData``.
        bursty: receive audio messages in bursts of 8 (content stays continuous).
        image_encoding: raw ``sensor_msgs/Image`` encoding, ``"jpeg"`` / ``"png"`` for
            ``sensor_msgs/CompressedImage``, or None for no camera.
        width: image width in pixels.
        height: image height in pixels.
        fps: camera frame rate in Hz.
        wrench: write force-torque messages on ``/ft_sensor``.
        wrench_rate: force-torque rate in Hz.
        wrench_stamped: ``WrenchStamped`` (True) or header-less ``Wrench`` (False).
        compression: None or ``"lz4"`` (ROS 1 chunk compression only).
        start_ns: bag time of the first message (ns).
        header_offset_ns: image and wrench header stamps are receive time minus this (ns).
        audio_receive: ``"end"``: an audio message is received when its buffer is full (at
            the end of its buffer, as real recorders publish); ``"start"``: at the time of
            its first sample.
        audio_latency_ns: transport latency added to every audio receive time (ns, >= 0).
        audio_header_offset_ns: ``AudioDataStamped`` stamps are the time of the buffer's
            first sample minus this (ns); None: ``header_offset_ns``.
        flashes_s: times (seconds from the bag's first message) of a click in the audio and
            an all-white camera frame.
        recorder: the audio recorder imitated (:mod:`.recorders`: topics, message types,
            sample codings, what a stamp marks); ``"audio_common"`` writes what it always
            did. :meth:`for_recorder` gives a recorder's typical settings.
        audio_jitter_ns: every audio receive time (and a stamp that marks it) gets an extra
            latency drawn uniformly from [0, audio_jitter_ns) ns with the spec's seed (< one
            block, so messages stay in order).
    """

    label: str = "leaf"
    contacts: tuple[tuple[float, float], ...] = ((3.0, 5.5), (9.0, 11.5))
    duration_s: float = 15.0
    embodiment: Literal["probe", "robot"] = "probe"
    seed: int = 0
    ros_version: int = 1
    sample_rate: int = 22050
    channels: int = 1
    audio_format: Literal["S16LE", "F32LE"] = "S16LE"
    samples_per_message: int = 1024
    audio_info: bool = True
    audio_stamped: bool = False
    bursty: bool = False
    image_encoding: ImageEncoding | None = "rgb8"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    wrench: bool = True
    wrench_rate: float = 250.0
    wrench_stamped: bool = True
    compression: Literal["lz4"] | None = None
    start_ns: int = 1_700_000_000_000_000_000
    header_offset_ns: int = 0
    audio_receive: Literal["end", "start"] = "end"
    audio_latency_ns: int = 0
    audio_header_offset_ns: int | None = None
    flashes_s: tuple[float, ...] = ()
    recorder: Recorder = "audio_common"
    audio_jitter_ns: int = 0

    @classmethod
    def for_recorder(cls, recorder: Recorder, **overrides: Any) -> BagSpec:
        """A spec with ``recorder``'s typical audio (sample rate, channels, coding, frames a
        block, whether an info topic is written; :data:`.recorders.RECORDERS`), then
        ``overrides`` (any field).

        Raises:
            ValueError: an unknown recorder or field, or a spec that cannot be written.
        """
        if recorder not in RECORDERS:
            msg = f"invalid BagSpec: recorder={recorder!r} must be one of {sorted(RECORDERS)}"
            raise ValueError(msg)
        unknown = sorted(set(overrides) - {f.name for f in fields(cls)})
        if unknown:
            msg = f"invalid BagSpec: no field(s) {', '.join(unknown)}"
            raise ValueError(msg)
        return cls(**{**RECORDERS[recorder].defaults, **overrides, "recorder": recorder})

    def __post_init__(self) -> None:
        problems: list[str] = recorder_problems(self)
        if self.label not in PEAK_FORCE_N:
            problems.append(f"label={self.label!r} must be one of {sorted(PEAK_FORCE_N)}")
        if self.embodiment not in ("probe", "robot"):
            problems.append(f"embodiment={self.embodiment!r} must be 'probe' or 'robot'")
        if self.ros_version not in (1, 2):
            problems.append(f"ros_version={self.ros_version!r} must be 1 or 2")
        if not self.duration_s > 0:
            problems.append(f"duration_s={self.duration_s} must be positive")
        if self.sample_rate <= 0 or self.channels <= 0 or self.samples_per_message <= 0:
            problems.append(
                f"sample_rate={self.sample_rate}, channels={self.channels}, "
                f"samples_per_message={self.samples_per_message} must be positive"
            )
        if self.audio_format not in SAMPLE_BYTES:
            problems.append(f"audio_format={self.audio_format!r} must be 'S16LE' or 'F32LE'")
        if self.image_encoding is not None and self.image_encoding not in (
            *RAW_ENCODINGS,
            *COMPRESSED_FORMATS,
        ):
            problems.append(f"image_encoding={self.image_encoding!r} is not supported")
        if self.width < 16 or self.height < 16 or self.fps <= 0:
            problems.append(
                f"width={self.width}, height={self.height} must be >= 16 and fps={self.fps} > 0"
            )
        if self.wrench_rate <= 0:
            problems.append(f"wrench_rate={self.wrench_rate} must be positive")
        if self.compression not in (None, "lz4"):
            problems.append(f"compression={self.compression!r} must be None or 'lz4'")
        if self.compression is not None and self.ros_version != 1:
            problems.append("compression='lz4' is only supported for ROS 1 bags")
        if self.start_ns - self.header_offset_ns < 0:
            problems.append(f"header_offset_ns={self.header_offset_ns} exceeds start_ns")
        if self.audio_receive not in ("end", "start"):
            problems.append(f"audio_receive={self.audio_receive!r} must be 'end' or 'start'")
        if self.audio_latency_ns < 0:
            problems.append(f"audio_latency_ns={self.audio_latency_ns} must be >= 0")
        if self.sample_rate > 0 and self.samples_per_message > 0 and (
            self.start_ns - self.audio_latency_ns - samples_ns(self.samples_per_message,
                                                                self.sample_rate)
            - (self.header_offset_ns if self.audio_header_offset_ns is None
               else self.audio_header_offset_ns) < 0
        ):
            problems.append("audio header stamps would be negative: "
                            f"audio_header_offset_ns={self.audio_header_offset_ns} is too large")
        if self.sample_rate > 0 and self.samples_per_message > 0 and not (
            0 <= self.audio_jitter_ns < samples_ns(self.samples_per_message, self.sample_rate)
        ):
            problems.append(f"audio_jitter_ns={self.audio_jitter_ns} must be >= 0 and shorter "
                            "than one audio message")
        if any(not 0 <= t < self.duration_s for t in self.flashes_s):
            problems.append(f"flashes_s={self.flashes_s} must lie in [0, {self.duration_s}) s")
        prev_end = 0.0
        for start, end in self.contacts:
            if not (prev_end <= start < end <= self.duration_s):
                problems.append(
                    f"contact ({start}, {end}) must be sorted, non-overlapping and inside "
                    f"[0, {self.duration_s}] s"
                )
            prev_end = end
        if problems:
            raise ValueError("invalid BagSpec: " + "; ".join(problems))


@dataclass(frozen=True, eq=False)
class BagTruth:
    """What :func:`~contact_viewer.synthetic.bag.write_bag` planted, for checking a reader
    against.

    Attributes:
        path: the written bag (a ``.bag`` file or a ROS 2 bag folder).
        spec: the spec it was written from.
        label: contact class.
        contacts_s: planted contacts, (start, end) seconds from the bag's first message.
        contact_samples: the same as [start, end) sample indices of the audio waveform.
        start_ns: bag time of the first message (ns).
        end_ns: bag time of the last message (ns).
        audio_t0_ns: bag time of audio sample 0 (ns); the first audio message is received
            one buffer plus ``audio_latency_ns`` later (``audio_receive="end"``).
        n_audio_samples: audio samples a channel in the whole bag.
        n_audio_messages: number of ``/audio`` messages.
        sample_rate: Hz.
        channels: audio channels.
        audio_format: ``"S16LE"`` or ``"F32LE"``.
        image_times_ns: receive time of every image (ns), int64, shape (n_images,).
        first_image: the first frame as rendered, (H, W, 3) uint8 RGB, before encoding (a
            mono encoding stores :func:`~contact_viewer.synthetic.scene.to_mono8` of it,
            mono16 that times 257; jpeg is lossy); None without camera.
        n_wrench: number of ``/ft_sensor`` messages.
        topics: topic -> message type (``pkg/msg/Name``) of every topic written.
        flash_samples: audio sample index of each flash's click onset.
        flash_frames: index (into ``image_times_ns``) of each flash's white frame; empty
            without camera.
        recorder: the recorder imitated (``spec.recorder``).
        audio_topic: the topic of the audio messages.
        audio_info_topic: the topic of the info messages, or None when none were written.
        audio_receive_ns: receive time (ns) of every audio message, int64, shape
            (n_audio_messages,).
        audio_stamps_ns: the stamp (``header.stamp``, RawAudio's ``timestamp``) of every
            audio message in ns, int64, same shape; None for messages without a stamp
            (``AudioData``).
        stamp_marks: what a stamp marks before the header offset is subtracted:
            ``"first_sample"`` (the block's first sample), ``"receive"`` (its publish
            time: the block's end plus latency, = its receive time), ``"none"``.
        audio_header_offset_ns: what was subtracted from every audio stamp (ns).
    """

    path: Path
    spec: BagSpec
    label: str
    contacts_s: tuple[tuple[float, float], ...]
    contact_samples: tuple[tuple[int, int], ...]
    start_ns: int
    end_ns: int
    audio_t0_ns: int
    n_audio_samples: int
    n_audio_messages: int
    sample_rate: int
    channels: int
    audio_format: str
    image_times_ns: npt.NDArray[np.int64]
    first_image: npt.NDArray[np.uint8] | None
    n_wrench: int
    topics: dict[str, str] = field(default_factory=dict)
    flash_samples: tuple[int, ...] = ()
    flash_frames: tuple[int, ...] = ()
    recorder: str = "audio_common"
    audio_topic: str = AUDIO_TOPIC
    audio_info_topic: str | None = None
    audio_receive_ns: npt.NDArray[np.int64] = field(
        default_factory=lambda: np.zeros(0, np.int64))
    audio_stamps_ns: npt.NDArray[np.int64] | None = None
    stamp_marks: str = "none"
    audio_header_offset_ns: int = 0

    def block_first_sample_ns(self) -> npt.NDArray[np.int64]:
        """Bag time (ns) of the first sample of every audio message, shape
        (n_audio_messages,): ``audio_t0_ns + samples_ns(k * samples_per_message, rate)``."""
        k = np.arange(self.n_audio_messages, dtype=np.int64)
        return np.asarray(self.audio_t0_ns + samples_ns(k * self.spec.samples_per_message,
                                                        self.sample_rate), dtype=np.int64)

    @property
    def image_topic(self) -> str | None:
        """The camera topic, or None without camera."""
        for topic in (IMAGE_TOPIC, COMPRESSED_IMAGE_TOPIC):
            if topic in self.topics:
                return topic
        return None


def contact_level(
    t_s: npt.ArrayLike, contacts: tuple[tuple[float, float], ...], *, approach_s: float = 0.5
) -> npt.NDArray[np.float64]:
    """How close the object is at times ``t_s`` (seconds from bag start), in [0, 1].

    1 inside a contact, ramping linearly from 0 over ``approach_s`` seconds before it and back
    to 0 over ``approach_s`` seconds after it; drives the camera picture.
    """
    t = np.asarray(t_s, dtype=np.float64)
    level = np.zeros_like(t)
    for start, end in contacts:
        rise = np.clip((t - (start - approach_s)) / approach_s, 0.0, 1.0)
        fall = np.clip(((end + approach_s) - t) / approach_s, 0.0, 1.0)
        level = np.maximum(level, np.minimum(rise, fall))
    return level


def force_level(
    t_s: npt.ArrayLike, contacts: tuple[tuple[float, float], ...], *, ramp_s: float = 0.15
) -> npt.NDArray[np.float64]:
    """Pressing force at times ``t_s`` (seconds), 0 outside contacts, smooth ramps of ramp_s."""
    t = np.asarray(t_s, dtype=np.float64)
    level = np.zeros_like(t)
    for start, end in contacts:
        ramp = min(ramp_s, 0.5 * (end - start))
        x = np.clip(np.minimum(t - start, end - t) / ramp, 0.0, 1.0)
        level = np.maximum(level, 0.5 - 0.5 * np.cos(np.pi * x))
    return level

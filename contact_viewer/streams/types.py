"""Value types shared by every stage after the bag reader.

Every time is an integer of nanoseconds on the bag's clock (``int64``); seconds relative to
the bag's first message and audio sample indices convert through the bag session's
``Timebase`` (``contact_viewer.session.timebase``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from contact_viewer.bag.roles import StreamRoles
from contact_viewer.bag.ros1_messages import MessageColumn
from contact_viewer.units import NS_PER_S

#: Mono samples handed out at once by :meth:`AudioStream.mono_blocks` (~3 s at 22.05 kHz).
AUDIO_BLOCK_SAMPLES = 1 << 16


def to_float32(stored: npt.NDArray[np.generic], full_scale: float | None
               ) -> npt.NDArray[np.float32]:
    """Stored samples as float32: integers divided by their full scale (a power of two, so
    the division is exact), floats as they are (a copy)."""
    values = stored.astype(np.float32)
    if full_scale is not None:
        values /= np.float32(full_scale)
    return values


def mix_to_mono(samples: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """Samples of shape (k, channels) mixed to mono, shape (k,): the channels' mean (one
    channel: itself, no copy)."""
    if samples.shape[1] == 1:
        return samples[:, 0]
    mixed: npt.NDArray[np.float32] = samples.mean(axis=1, dtype=np.float32)
    return mixed


@dataclass
class AudioStream:
    """Decoded contact-mic audio, stored compactly.

    The samples are kept as the recorder coded them (``int16`` for ``S16LE``, ``int8`` for
    ``S8`` / ``U8``, ``int32`` for ``S24LE`` / ``S32LE``, ``float32`` for float codings) and
    turned into float32 full scale [-1, 1] only where asked (:attr:`samples`, :meth:`block`,
    :meth:`mono_blocks`), so an hour of 22.05 kHz mono S16 costs 159 MB, not 318 MB.
    The float32 values are exactly those of decoding the bytes to float32 directly.

    Attributes:
        stored: shape (n, channels), the coded values (see above); ``U8`` is stored
            shifted to signed (``u - 128``).
        full_scale: what an integer coding is divided by (``2**15`` for S16), None for
            float codings.
        sample_rate: Hz.
        format: the decoded coding, e.g. ``S16LE`` or ``F32LE``.
        t0_ns: bag time of the first sample (ns): the first audio message's time, minus its
            buffer's duration when that time marks the buffer's end (``stamp == "end"``).
        topic: the topic it came from.
        warnings: what decoding noticed (NaN samples zeroed, duration mismatch, ...).
        time_source: ``receive`` (bag receive times) or ``header`` (header stamps).
        stamp: what the first message's time was taken to mark: ``end`` (its buffer's end)
            or ``start`` (its first sample).
        recorder: the recorder family it was read as (``audio_common``, ``sounddevice_ros``,
            ``foxglove_raw_audio``, ``naoqi``, ``generic``: ``bag.audio_sources``).
        kept: False when the reader counted the samples without keeping them
            (``read_bag(keep_audio=False)``, for ``info``): the shape is right, the values
            cannot be read.
    """

    stored: npt.NDArray[np.generic]
    full_scale: float | None
    sample_rate: int
    format: str
    t0_ns: int
    topic: str
    warnings: list[str] = field(default_factory=list)
    time_source: str = "receive"
    stamp: str = "end"
    recorder: str = "audio_common"
    kept: bool = True

    @property
    def channels(self) -> int:
        return int(self.stored.shape[1])

    @property
    def n_samples(self) -> int:
        return int(self.stored.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate

    @property
    def nbytes(self) -> int:
        """Bytes the stored samples take."""
        return int(self.stored.nbytes) if self.kept else 0

    def block(self, start: int, stop: int) -> npt.NDArray[np.float32]:
        """Samples ``start .. stop - 1`` (clipped to the stream) as float32, shape (k, channels)."""
        if not self.kept:
            raise ValueError(f"audio of {self.topic} was counted, not kept")
        return to_float32(self.stored[max(0, start):max(0, stop)], self.full_scale)

    def mono_block(self, start: int, stop: int) -> npt.NDArray[np.float32]:
        """Samples ``start .. stop - 1`` mixed to mono (the channels' mean), shape (k,), float32."""
        return mix_to_mono(self.block(start, stop))

    def mono_blocks(self, block_samples: int = AUDIO_BLOCK_SAMPLES
                    ) -> Iterator[tuple[int, npt.NDArray[np.float32]]]:
        """(index of the first sample, mono float32 samples) in consecutive blocks: the
        whole stream without ever holding it as float32."""
        for start in range(0, self.n_samples, block_samples):
            yield start, self.mono_block(start, start + block_samples)

    @property
    def samples(self) -> npt.NDArray[np.float32]:
        """All samples as float32 full scale, shape (n, channels): a new array each call
        (4 bytes a sample: prefer :meth:`block` / :meth:`mono_blocks` on long streams)."""
        return self.block(0, self.n_samples)

    @property
    def mono(self) -> npt.NDArray[np.float32]:
        """The channels mixed to mono (their mean), shape (n,), float32: a new array each call."""
        return self.mono_block(0, self.n_samples)

    def times_ns(self) -> npt.NDArray[np.int64]:
        """Bag time of every sample: t0 + i / sample_rate (from the sample count)."""
        offsets = np.arange(self.n_samples, dtype=np.int64) * NS_PER_S // self.sample_rate
        return self.t0_ns + offsets


@dataclass(frozen=True)
class MonoSamples:
    """An audio stream's mono mix read on demand (``signals.spectrogram.SampleSource``): the
    samples of :attr:`AudioStream.mono`, converted a stretch at a time, never held whole."""

    audio: AudioStream

    def __len__(self) -> int:
        return self.audio.n_samples

    def read(self, start: int, stop: int) -> npt.NDArray[np.float32]:
        """Samples ``start .. stop - 1``, float32, shape (k,)."""
        return self.audio.mono_block(start, stop)


@dataclass
class ImageFrame:
    """One camera frame, either still encoded (passed through) or decoded.

    Attributes:
        t_ns: bag time of the frame on the chosen clock.
        topic: the topic it came from.
        encoded: compressed bytes (JPEG / PNG) when the bag held them, else None.
        media_type: ``image/jpeg`` or ``image/png`` for ``encoded``.
        pixels: decoded array (H, W, 3) uint8 RGB, (H, W) uint8 mono, or (H, W) uint16 depth.
        color_model: ``RGB``, ``RGBA``, ``L`` (mono) or ``depth`` for ``pixels``.
    """

    t_ns: int
    topic: str
    encoded: bytes | None = None
    media_type: str | None = None
    pixels: npt.NDArray[np.generic] | None = None
    color_model: str = "RGB"


@dataclass(frozen=True)
class EncodedFrames:
    """Several compressed frames of one camera at once, as a ROS 1 chunk holds them.

    Attributes:
        topic: the topic they came from.
        pictures: each frame's JPEG / PNG bytes (``pictures.spans`` into ``pictures.buffer``,
            valid only during the sink's call: the reader reuses it, so a sink copies what
            it keeps) and its bag time on the chosen clock (``pictures.times``).
        media_type: ``image/jpeg`` or ``image/png``, the same for all.
    """

    topic: str
    pictures: MessageColumn
    media_type: str

    def __len__(self) -> int:
        return len(self.pictures)

    def select(self, keep: npt.NDArray[np.bool_]) -> EncodedFrames:
        """The frames where ``keep`` (shape (n,)) is True."""
        return EncodedFrames(self.topic, self.pictures.select(keep), self.media_type)


@runtime_checkable
class FrameColumnSink(Protocol):
    """A frame sink that also takes a chunk's compressed frames at once (the bag reader
    hands those to :meth:`add_encoded` instead of one :class:`ImageFrame` each)."""

    def __call__(self, frame: ImageFrame) -> None: ...

    def add_encoded(self, frames: EncodedFrames) -> None: ...


@dataclass
class WrenchStream:
    """Force-torque samples.

    Attributes:
        t_ns: shape (n,), int64 bag times.
        values: shape (n, 6), float64: force x, y, z (N), torque x, y, z (N m).
        topic: the topic it came from.
    """

    t_ns: npt.NDArray[np.int64]
    values: npt.NDArray[np.float64]
    topic: str

    @property
    def force_magnitude(self) -> npt.NDArray[np.float64]:
        """|F| in newtons, shape (n,)."""
        magnitude: npt.NDArray[np.float64] = np.linalg.norm(self.values[:, :3], axis=1)
        return magnitude


@dataclass(frozen=True)
class TopicStats:
    """One topic of a bag.

    Attributes:
        topic, msgtype: name and rosbags type (``pkg/msg/Name``).
        count: messages.
        rate_hz: messages per second over the topic's own span (0 for fewer than 2).
    """

    topic: str
    msgtype: str
    count: int
    rate_hz: float

    def to_dict(self) -> dict[str, object]:
        return {"topic": self.topic, "type": self.msgtype, "count": self.count,
                "rate_hz": round(self.rate_hz, 3)}


@dataclass
class BagData:
    """What one pass over a bag yields, minus the camera frames (which are streamed).

    Attributes:
        path: the bag.
        start_ns, end_ns: time of the first and last message of any topic.
        audio: the audio, or None when the bag has none.
        wrench: force-torque, or None.
        image_times_ns: time of every camera frame of the primary camera, sorted.
        image_topic: that camera's topic, or None.
        topics: per-topic statistics of the whole bag.
        roles: which topic plays which role (a ``StreamRoles``).
        warnings: everything the reader noticed.
    """

    path: Path
    start_ns: int
    end_ns: int
    audio: AudioStream | None
    wrench: WrenchStream | None
    image_times_ns: npt.NDArray[np.int64]
    image_topic: str | None
    topics: list[TopicStats] = field(default_factory=list)
    roles: StreamRoles | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / NS_PER_S

    @property
    def audio_offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample (0 without audio).

        Negative when the audio is the bag's first topic: its first message arrives when
        its buffer is full, one buffer after the buffer's first sample.
        """
        return (self.audio.t0_ns - self.start_ns) / NS_PER_S if self.audio else 0.0

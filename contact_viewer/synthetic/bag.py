"""Writing seeded synthetic contact-microphone bags (ROS 1 ``.bag`` or ROS 2 mcap folders).

Topics written (a ROS 1 bag names the types without ``/msg/``):

* ``/audio_info``: ``audio_common_msgs/msg/AudioInfo``, one message, optional.
* ``/audio``: ``audio_common_msgs/msg/AudioData`` (or ``AudioDataStamped``).
* Or, with ``BagSpec.recorder`` other than ``"audio_common"``, the audio (and info) topics
  of that recorder, ``sounddevice_ros``, Foxglove ``RawAudio``, NAOqi ``AudioBuffer`` or a
  generic one-array message, with its block sizes and stamps: see :mod:`.recorders`. The
  conventions below hold for every recorder, except that only audio_common's AudioInfo is
  the bag's first message (sounddevice_ros writes one just before every block).
* ``/camera1/color/image_raw``: ``sensor_msgs/msg/Image`` (raw encodings), or
  ``/camera1/color/image_raw/compressed``: ``sensor_msgs/msg/CompressedImage`` (jpeg, png).
* ``/ft_sensor``: ``geometry_msgs/msg/WrenchStamped`` (or header-less ``Wrench``).

Time conventions (all integers are nanoseconds on the bag clock):

* The bag's first message is at ``spec.start_ns``: the AudioInfo (and the first wrench), or,
  with neither, the first audio message. ``BagSpec.contacts`` and ``BagTruth.contacts_s`` are
  seconds relative to that first message.
* ``audio_t0_ns`` = time of audio sample 0 = ``start_ns + 5 ms`` when an AudioInfo or a
  wrench is the bag's first message. Sample ``i`` of the waveform is at
  ``audio_t0_ns + i / sample_rate``: a contact from ``s`` to ``e`` seconds occupies samples
  ``round((s * 1e9 + start_ns - audio_t0_ns) * sample_rate / 1e9)`` up to the same for ``e``
  (:attr:`BagTruth.contact_samples`).
* Audio message ``k`` (``samples_per_message`` = ``n`` samples a channel, interleaved) is
  received the way ``audio_capture`` publishes: when its buffer is full, i.e. at the END of
  its buffer, ``audio_t0_ns + round((k + 1) * n * 1e9 / sample_rate) + audio_latency_ns``
  (``audio_receive="end"``, the default; the end of a buffer is one sample period after
  its last sample). ``audio_receive="start"`` receives it at the time of its first sample,
  ``audio_t0_ns + round(k * n * 1e9 / sample_rate) + audio_latency_ns``. When the first
  audio message is the bag's first message it is received at ``start_ns``, so sample 0 lies
  one buffer (plus the latency) before the bag's first message. In bursty mode groups of 8
  messages are received 2 µs apart at the time of the group's first message; the content
  stays continuous, so only the sample count gives audio time.
* ``AudioDataStamped`` header stamps mark the buffer's FIRST sample (as ``audio_capture``
  stamps its GStreamer PTS): ``audio_t0_ns + round(k * n * 1e9 / sample_rate)`` minus
  ``audio_header_offset_ns`` (default ``header_offset_ns``); a large offset puts them on
  another clock (e.g. the monotonic clock, seconds since boot).
* ``flashes_s``: at each time the audio has a click (a 0.8 full-scale pulse decaying over
  ~2 ms, its onset at sample :attr:`BagTruth.flash_samples`) and the camera frame received
  nearest that time (:attr:`BagTruth.flash_frames`) is all white.
* Wrench ``k`` at ``start_ns + round(k * 1e9 / wrench_rate)``; image ``k`` at
  ``start_ns + 10 ms + round(k * 1e9 / fps)`` (the picture shows the scene at that time);
  every message is before ``start_ns + duration_s``. Image and wrench header stamps are
  receive time minus ``header_offset_ns``.
* Messages are written in time order across all topics (ties: info, audio, wrench, image).

What to write and what was planted (:class:`~.spec.BagSpec`, :class:`~.spec.BagTruth`, the
topics and the contact profiles) are in :mod:`.spec`; this module only writes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from contact_viewer.bag.msgdefs import (
    AUDIO_DATA_STAMPED,
    MSG_FILES,
    connection_definition,
    msg_text,
    register_msg_texts,
    typestore_with_audio,
)
from contact_viewer.synthetic.recorders import (
    MIC_BLOCK,
    RECORDERS,
    audio_message,
    info_message,
    mic_block_text,
)
from contact_viewer.synthetic.scene import SceneRenderer, compress_frame, image_payload
from contact_viewer.synthetic.sounds import background_noise, contact_sound
from contact_viewer.synthetic.spec import (
    COMPRESSED_FORMATS,
    COMPRESSED_IMAGE_MSG,
    COMPRESSED_IMAGE_TOPIC,
    IMAGE_MSG,
    IMAGE_TOPIC,
    PEAK_FORCE_N,
    SAMPLE_BYTES,
    WRENCH_MSG,
    WRENCH_STAMPED_MSG,
    WRENCH_TOPIC,
    BagSpec,
    BagTruth,
    contact_level,
    force_level,
    samples_ns,
)
from contact_viewer.units import NS_PER_S

__all__ = ["write_bag"]

#: Receive-time offset of the first audio message after the bag's first message (ns).
AUDIO_OFFSET_NS: Final = 5_000_000
#: Receive-time offset of the first image after the bag's first message (ns).
IMAGE_OFFSET_NS: Final = 10_000_000
#: Messages per receive burst in bursty mode, and their spacing within a burst (ns).
BURST_SIZE: Final = 8
BURST_SPACING_NS: Final = 2_000

#: Flash click: peak (full scale) and decay time constant (s).
FLASH_CLICK_PEAK: Final = 0.8
_FLASH_CLICK_TAU_S: Final = 0.0004


@dataclass
class _Plan:
    """Message times (ns) of every stream of one bag."""

    info_ns: list[int]
    audio_ns: npt.NDArray[np.int64]
    wrench_ns: npt.NDArray[np.int64]
    image_ns: npt.NDArray[np.int64]
    audio_t0_ns: int


def _audio_times(spec: BagSpec, audio_t0: int, k: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Receive times (ns) of audio messages ``k`` (see the module docstring)."""
    spm, rate = spec.samples_per_message, spec.sample_rate
    msg_ns = spm * NS_PER_S / rate
    first = (k // BURST_SIZE) * BURST_SIZE if spec.bursty else k
    if spec.audio_receive == "start":
        t = audio_t0 + np.round(first * msg_ns).astype(np.int64)
    else:
        t = audio_t0 + samples_ns((first + 1) * spm, rate).astype(np.int64)
    if spec.bursty:
        t = t + (k % BURST_SIZE) * BURST_SPACING_NS
    if spec.audio_jitter_ns and k.size:
        jitter = np.random.default_rng([spec.seed, 3]).random(int(k.max()) + 1)
        t = t + np.floor(jitter[k] * spec.audio_jitter_ns).astype(np.int64)
    return np.asarray(t + spec.audio_latency_ns, dtype=np.int64)


def _plan(spec: BagSpec) -> _Plan:
    start = spec.start_ns
    limit = start + round(spec.duration_s * NS_PER_S)  # every message strictly before this
    leading_info = spec.audio_info and spec.recorder == "audio_common"
    if leading_info or spec.wrench:
        audio_t0 = start + AUDIO_OFFSET_NS
    else:  # the first audio message is the bag's first message
        audio_t0 = start - int(_audio_times(spec, 0, np.zeros(1, np.int64))[0])
    msg_ns = spec.samples_per_message * NS_PER_S / spec.sample_rate
    n_audio = max(1, int(np.ceil((limit - audio_t0) / msg_ns)))
    audio_ns = _audio_times(spec, audio_t0, np.arange(n_audio, dtype=np.int64))
    audio_ns = audio_ns[audio_ns < limit]
    wrench_ns = np.zeros(0, dtype=np.int64)
    if spec.wrench:
        n = int(np.ceil((limit - start) * spec.wrench_rate / NS_PER_S))
        wrench_ns = start + np.round(np.arange(n) * NS_PER_S / spec.wrench_rate).astype(np.int64)
        wrench_ns = wrench_ns[wrench_ns < limit]
    image_ns = np.zeros(0, dtype=np.int64)
    if spec.image_encoding is not None:
        first = start + IMAGE_OFFSET_NS
        n = max(0, int(np.ceil((limit - first) * spec.fps / NS_PER_S)))
        image_ns = first + np.round(np.arange(n) * NS_PER_S / spec.fps).astype(np.int64)
        image_ns = image_ns[image_ns < limit]
    if not spec.audio_info:
        info_ns: list[int] = []
    else:  # audio_common: once at the start; sounddevice_ros: with every block
        info_ns = [start] if leading_info else audio_ns.tolist()
    return _Plan(info_ns, audio_ns, wrench_ns, image_ns, audio_t0)


def _sample_at(spec: BagSpec, t_s: float, audio_t0_ns: int) -> int:
    """Index of the sample at ``t_s`` seconds from the bag's first message."""
    return round((t_s * NS_PER_S + spec.start_ns - audio_t0_ns) * spec.sample_rate / NS_PER_S)


def _audio_waveform(
    spec: BagSpec, n: int, audio_t0_ns: int
) -> tuple[npt.NDArray[np.float32], tuple[tuple[int, int], ...], tuple[int, ...]]:
    """The whole recording, (n, channels) float32, the planted [start, end) samples and the
    flash clicks' onset samples."""
    rng = np.random.default_rng([spec.seed, 0])
    y = np.stack(
        [
            background_noise(n, spec.sample_rate, embodiment=spec.embodiment, rng=rng)
            for _ in range(spec.channels)
        ],
        axis=1,
    )
    planted: list[tuple[int, int]] = []
    for start_s, end_s in spec.contacts:
        i0, i1 = (min(n, max(0, _sample_at(spec, s, audio_t0_ns))) for s in (start_s, end_s))
        if i1 <= i0:
            continue
        sound = contact_sound(spec.label, i1 - i0, spec.sample_rate, rng)
        for ch in range(spec.channels):
            y[i0:i1, ch] += sound * (1.0 if ch == 0 else 0.85)
        planted.append((i0, i1))
    clicks: list[int] = []
    width = max(1, round(6 * _FLASH_CLICK_TAU_S * spec.sample_rate))
    click = FLASH_CLICK_PEAK * np.exp(-np.arange(width) / (_FLASH_CLICK_TAU_S * spec.sample_rate))
    for t_s in spec.flashes_s:
        i = _sample_at(spec, t_s, audio_t0_ns)
        if 0 <= i < n:
            m = min(width, n - i)
            y[i : i + m] += click[:m, None]
            clicks.append(i)
    return np.clip(y, -1.0, 1.0), tuple(planted), tuple(clicks)


def _encode_audio(y: npt.NDArray[np.float32], audio_format: str) -> npt.NDArray[np.uint8]:
    """Interleaved little-endian bytes of (n, channels) float samples."""
    if audio_format == "S16LE":
        data = np.clip(np.round(y * 32767.0), -32768, 32767).astype("<i2")
    else:
        data = y.astype("<f4")
    return np.ascontiguousarray(data).reshape(-1).view(np.uint8)


class _Output:
    """One ROS 1 or ROS 2 writer behind a common add/write interface."""

    def __init__(self, path: Path, spec: BagSpec) -> None:
        self.ros_version = spec.ros_version
        self.store = typestore_with_audio(spec.ros_version)
        self.writer: Writer1 | Writer2
        if spec.ros_version == 1:
            self.writer = Writer1(path)
            if spec.compression == "lz4":
                self.writer.set_compression(Writer1.CompressionFormat.LZ4)
        else:
            self.writer = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
        # The recorders' own types are embedded with their verbatim .msg texts.
        self.texts = {name: msg_text(name, spec.ros_version) for name in MSG_FILES}
        if spec.recorder == "generic":
            self.texts[MIC_BLOCK] = mic_block_text()
            register_msg_texts(self.store, {MIC_BLOCK: self.texts[MIC_BLOCK]})
        self.serialize: Callable[[Any, str], memoryview] = (
            self.store.serialize_ros1 if spec.ros_version == 1 else self.store.serialize_cdr
        )
        self.types = self.store.types

    def add_connection(self, topic: str, msgtype: str) -> Any:
        """A connection of ``msgtype``, defined as its recorder defines it."""
        if msgtype not in self.texts:
            return self.writer.add_connection(topic, msgtype, typestore=self.store)
        msgdef, digest = connection_definition(self.store, msgtype, self.texts[msgtype],
                                               self.ros_version)
        if isinstance(self.writer, Writer1):
            return self.writer.add_connection(topic, msgtype, msgdef=msgdef, md5sum=digest)
        return self.writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=digest)

    def header(self, seq: int, stamp_ns: int, frame_id: str) -> Any:
        stamp = self.types["builtin_interfaces/msg/Time"](
            sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S
        )
        header_type = self.types["std_msgs/msg/Header"]
        if self.ros_version == 1:
            return header_type(seq=seq, stamp=stamp, frame_id=frame_id)
        return header_type(stamp=stamp, frame_id=frame_id)


def write_bag(path: Path, spec: BagSpec) -> BagTruth:
    """Write a synthetic bag described by ``spec`` to ``path`` and return what it holds.

    Args:
        path: a new ``.bag`` file (``ros_version`` 1) or a new bag folder (2).
        spec: what to write.

    Returns:
        The ground truth of the written bag (see the module docstring for time conventions).

    Raises:
        FileExistsError: ``path`` exists (bags are never overwritten).
        ValueError: a ROS 1 path without the ``.bag`` suffix.

    Frames are rendered, encoded and written one at a time (never all held in memory).
    """
    path = Path(path)
    if path.exists():
        msg = f"{path} exists already; not overwriting"
        raise FileExistsError(msg)
    if spec.ros_version == 1 and path.suffix != ".bag":
        msg = f"{path}: a ROS 1 bag must end in .bag"
        raise ValueError(msg)

    plan = _plan(spec)
    spm = spec.samples_per_message
    n_samples = plan.audio_ns.size * spm
    wave, planted, clicks = _audio_waveform(spec, n_samples, plan.audio_t0_ns)
    audio_bytes = _encode_audio(wave, spec.audio_format)
    bytes_per_msg = spm * spec.channels * SAMPLE_BYTES[spec.audio_format]
    del wave

    out = _Output(path, spec)
    t = out.types
    recorder = RECORDERS[spec.recorder]
    audio_topic = recorder.audio_topic
    audio_type = AUDIO_DATA_STAMPED if spec.audio_stamped else recorder.audio_type
    compressed = spec.image_encoding in COMPRESSED_FORMATS
    image_topic = COMPRESSED_IMAGE_TOPIC if compressed else IMAGE_TOPIC
    topics: dict[str, str] = {}
    info_topic = recorder.info_topic if spec.audio_info else None
    if info_topic is not None and recorder.info_type is not None:
        topics[info_topic] = recorder.info_type
    topics[audio_topic] = audio_type
    if spec.wrench:
        topics[WRENCH_TOPIC] = WRENCH_STAMPED_MSG if spec.wrench_stamped else WRENCH_MSG
    if spec.image_encoding is not None:
        topics[image_topic] = COMPRESSED_IMAGE_MSG if compressed else IMAGE_MSG

    renderer = (
        SceneRenderer(spec.label, spec.width, spec.height, seed=spec.seed)
        if spec.image_encoding is not None
        else None
    )
    image_rng = np.random.default_rng([spec.seed, 2])
    wrench_rng = np.random.default_rng([spec.seed, 1])
    first_image: npt.NDArray[np.uint8] | None = None
    off = spec.header_offset_ns
    audio_off = off if spec.audio_header_offset_ns is None else spec.audio_header_offset_ns
    msg_ns = spm * NS_PER_S / spec.sample_rate
    k_audio = np.arange(plan.audio_ns.size, dtype=np.int64)
    stamp_marks = "first_sample" if spec.audio_stamped else recorder.stamp
    if stamp_marks == "receive":
        audio_stamps: npt.NDArray[np.int64] | None = plan.audio_ns - audio_off
    elif spec.audio_stamped:  # audio_common's AudioDataStamped, as it always was
        audio_stamps = plan.audio_t0_ns + np.round(k_audio * msg_ns).astype(np.int64) - audio_off
    elif stamp_marks == "first_sample":
        audio_stamps = plan.audio_t0_ns + samples_ns(k_audio * spm, spec.sample_rate) - audio_off
    else:
        audio_stamps = None
    flash_frames = tuple(
        int(np.argmin(np.abs(plan.image_ns - (spec.start_ns + round(t_s * NS_PER_S)))))
        for t_s in spec.flashes_s
    ) if plan.image_ns.size else ()

    # Wrench values, vectorised: (n, 6) force xyz (N) and torque xyz (N m).
    wrench_s = (plan.wrench_ns - spec.start_ns) / NS_PER_S
    press = force_level(wrench_s, spec.contacts) * PEAK_FORCE_N[spec.label]
    wrench_vals = wrench_rng.normal(0.0, 0.03, size=(wrench_s.size, 6))
    wrench_vals[:, 2] += 0.2 + press
    wrench_vals[:, 3:5] += 0.02 * press[:, None]

    image_level = contact_level((plan.image_ns - spec.start_ns) / NS_PER_S, spec.contacts)

    # Stream id per message: 0 info, 1 audio, 2 wrench, 3 image; merged by (time, stream).
    times = np.concatenate(
        [np.asarray(plan.info_ns, np.int64), plan.audio_ns, plan.wrench_ns, plan.image_ns]
    )
    streams = np.concatenate(
        [
            np.full(len(plan.info_ns), 0),
            np.full(plan.audio_ns.size, 1),
            np.full(plan.wrench_ns.size, 2),
            np.full(plan.image_ns.size, 3),
        ]
    )
    index = np.concatenate(
        [
            np.arange(len(plan.info_ns)),
            np.arange(plan.audio_ns.size),
            np.arange(plan.wrench_ns.size),
            np.arange(plan.image_ns.size),
        ]
    )
    order = np.lexsort((index, streams, times))

    def messages() -> Iterator[tuple[str, int, Any]]:
        nonlocal first_image
        for j in order.tolist():
            stream, k, t_ns = int(streams[j]), int(index[j]), int(times[j])
            if stream == 0:
                assert info_topic is not None
                yield info_topic, t_ns, info_message(spec, t, out.header, k, t_ns - audio_off)
            elif stream == 1:
                block = audio_bytes[k * bytes_per_msg : (k + 1) * bytes_per_msg]
                stamp = 0 if audio_stamps is None else int(audio_stamps[k])
                yield audio_topic, t_ns, audio_message(spec, t, out.header, k, block, stamp)
            elif stream == 2:
                v = wrench_vals[k].tolist()
                wrench = t[WRENCH_MSG](
                    force=t["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2]),
                    torque=t["geometry_msgs/msg/Vector3"](x=v[3], y=v[4], z=v[5]),
                )
                if spec.wrench_stamped:
                    wrench = t[WRENCH_STAMPED_MSG](
                        header=out.header(k, t_ns - off, "ft_sensor"),
                        wrench=wrench,
                    )
                yield WRENCH_TOPIC, t_ns, wrench
            else:
                assert renderer is not None and spec.image_encoding is not None
                frame = renderer.render(
                    float(image_level[k]), (t_ns - spec.start_ns) / NS_PER_S, image_rng
                )
                if first_image is None:
                    first_image = frame.copy()
                if k in flash_frames:
                    frame = np.full_like(frame, 255)
                header = out.header(k, t_ns - off, "camera1_color_optical_frame")
                if compressed:
                    yield (
                        image_topic,
                        t_ns,
                        t[COMPRESSED_IMAGE_MSG](
                            header=header,
                            format=COMPRESSED_FORMATS[spec.image_encoding],
                            data=compress_frame(frame, spec.image_encoding),
                        ),
                    )
                else:
                    flat, step = image_payload(frame, spec.image_encoding)
                    yield (
                        image_topic,
                        t_ns,
                        t[IMAGE_MSG](
                            header=header,
                            height=spec.height,
                            width=spec.width,
                            encoding=spec.image_encoding,
                            is_bigendian=0,
                            step=step,
                            data=flat,
                        ),
                    )

    end_ns = int(times.max())
    with out.writer as writer:
        conns = {
            topic: out.add_connection(topic, msgtype) for topic, msgtype in topics.items()
        }
        for topic, t_ns, message in messages():
            writer.write(conns[topic], t_ns, out.serialize(message, topics[topic]))

    contacts_s = tuple(
        (
            (plan.audio_t0_ns - spec.start_ns + i0 * NS_PER_S / spec.sample_rate) / NS_PER_S,
            (plan.audio_t0_ns - spec.start_ns + i1 * NS_PER_S / spec.sample_rate) / NS_PER_S,
        )
        for i0, i1 in planted
    )
    return BagTruth(
        path=path,
        spec=spec,
        label=spec.label,
        contacts_s=contacts_s,
        contact_samples=planted,
        start_ns=int(times.min()),
        end_ns=end_ns,
        audio_t0_ns=plan.audio_t0_ns,
        n_audio_samples=n_samples,
        n_audio_messages=int(plan.audio_ns.size),
        sample_rate=spec.sample_rate,
        channels=spec.channels,
        audio_format=spec.audio_format,
        image_times_ns=plan.image_ns.copy(),
        first_image=first_image,
        n_wrench=int(plan.wrench_ns.size),
        topics=topics,
        flash_samples=clicks,
        flash_frames=flash_frames,
        recorder=spec.recorder,
        audio_topic=audio_topic,
        audio_info_topic=info_topic,
        audio_receive_ns=plan.audio_ns.copy(),
        audio_stamps_ns=audio_stamps,
        stamp_marks=stamp_marks,
        audio_header_offset_ns=audio_off,
    )

"""Bags of any sample coding, without AudioInfo, written with rosbags as a recorder writes them.

The synthetic writer (``contact_viewer.synthetic``) codes S16LE and F32LE only; these bags
carry the synthetic sounds (``synthetic.sounds.planted_signal``: background noise with
contacts planted at known times) in any coding of ``streams.audio.SAMPLE_FORMATS``, in
``audio_common_msgs/AudioData`` messages of ``samples_per_message`` frames, each received at
the end of its buffer plus 1 ms, the first at 1 s. Used by tests/streams/test_diagnose.py and
benchmarks/bench_diagnose.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from rosbags.rosbag1 import Writer

from contact_viewer.bag.msgdefs import AUDIO_DATA, AUDIO_INFO, typestore_with_audio
from contact_viewer.streams.audio import SAMPLE_FORMATS
from contact_viewer.streams.diagnose import Reading
from contact_viewer.synthetic.sounds import Embodiment, planted_signal

T0_NS = 1_000_000_000
LATENCY_NS = 1_000_000


def encode_pcm(y: npt.NDArray[np.floating], sample_format: str) -> bytes:
    """Interleaved bytes of (n, channels) samples in full scale [-1, 1]: the inverse of
    ``streams.audio.decode_pcm`` (integers rounded and clipped to their range)."""
    y = np.asarray(y, np.float64)
    dtype, scale = SAMPLE_FORMATS[sample_format]
    if sample_format == "U8":
        return np.clip(np.round(y * 128 + 128), 0, 255).astype(np.uint8).tobytes()
    if sample_format == "S24LE":
        v = np.clip(np.round(y * 2**23), -(2**23), 2**23 - 1).astype(np.int32)
        return np.stack([(v >> s) & 0xFF for s in (0, 8, 16)], axis=-1).astype(np.uint8).tobytes()
    if scale is None:  # floats
        return np.ascontiguousarray(y.astype(dtype)).tobytes()
    info = np.iinfo(np.dtype(dtype))
    return np.clip(np.round(y * scale), info.min, info.max).astype(dtype).tobytes()


@dataclass(frozen=True)
class FormatBag:
    """A written bag and what it holds.

    Attributes:
        path: the ROS 1 bag.
        reading: its true coding, rate and channels.
        contacts_s: planted contacts, seconds from the first sample.
        n_frames: frames a channel.
    """

    path: Path
    reading: Reading
    contacts_s: tuple[tuple[float, float], ...]
    n_frames: int


def write_format_bag(
    path: Path, reading: Reading, *, duration_s: float = 4.0,
    contacts_s: tuple[tuple[float, float], ...] = ((1.5, 2.5),), label: str = "twig",
    embodiment: Embodiment = "probe", samples_per_message: int = 1024, seed: int = 0,
    info_rate: int | None = None,
) -> FormatBag:
    """Write ``duration_s`` of planted sound coded as ``reading``: no AudioInfo, or one
    saying ``info_rate`` Hz (and the true coding and channels)."""
    rate = reading.sample_rate
    y = np.stack([planted_signal(label, contacts_s, duration_s, rate,
                                 rng=np.random.default_rng([seed, c]),
                                 embodiment=embodiment)
                  for c in range(reading.channels)], axis=1)
    data = np.frombuffer(encode_pcm(np.clip(y, -1.0, 1.0), reading.sample_format), np.uint8)
    frame = data.size // y.shape[0]
    store = typestore_with_audio(1)
    with Writer(path) as writer:
        if info_rate is not None:
            info = writer.add_connection("/audio_info", AUDIO_INFO, typestore=store)
            writer.write(info, T0_NS, store.serialize_ros1(store.types[AUDIO_INFO](
                channels=reading.channels, sample_rate=info_rate,
                sample_format=reading.sample_format, bitrate=0, coding_format="wave"),
                AUDIO_INFO))
        conn = writer.add_connection("/audio", AUDIO_DATA, typestore=store)
        for first in range(0, y.shape[0], samples_per_message):
            n = min(samples_per_message, y.shape[0] - first)
            t_ns = T0_NS + round((first + n) * 1e9 / rate) + LATENCY_NS
            msg = store.types[AUDIO_DATA](data=data[first * frame:(first + n) * frame])
            writer.write(conn, t_ns, store.serialize_ros1(msg, AUDIO_DATA))
    return FormatBag(path=path, reading=reading, contacts_s=contacts_s, n_frames=y.shape[0])

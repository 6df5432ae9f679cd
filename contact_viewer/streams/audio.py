"""Decoding contact-mic audio: sample bytes of any recorder into one stream.

The format (sample coding, rate, channels) comes from an info message or the audio messages
themselves when the bag has them, else from options (which recorder says what:
:mod:`contact_viewer.bag.audio_sources`; reading its messages: :mod:`.audio_input`).
Sample times come from the sample count and the first message's time, never from
per-message receive times: real recorders publish in bursts.

Stamp conventions (what the first message's time marks; ``n0`` = samples a channel in the
first message, ``rate`` in Hz):

* ``end``: the END of the message's buffer. A recorder publishes a buffer when it is full
  (audio_common's ``audio_capture``, and any node that fills a block and then publishes it),
  so a receive time marks the buffer's last sample: sample 0 is at ``t_first - n0 / rate``
  (the buffer's end is taken as one sample period after its last sample). The default for
  receive times.
* ``start``: the buffer's FIRST sample: sample 0 is at ``t_first``. ``audio_capture`` stamps
  ``AudioDataStamped`` headers with the buffer's GStreamer PTS, its first sample: the
  default for header stamps.

Either way sample ``i`` is at ``t0 + i / rate``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import StreamError
from contact_viewer.streams.types import AudioStream, to_float32
from contact_viewer.units import NS_PER_S

#: Sample codings we decode: numpy dtype and full-scale divisor (None: already float).
SAMPLE_FORMATS: dict[str, tuple[str, float | None]] = {
    "S8": ("i1", 2.0**7),
    "U8": ("u1", None),  # offset binary, handled below
    "S16LE": ("<i2", 2.0**15),
    "S16BE": (">i2", 2.0**15),
    "S24LE": ("S24LE", 2.0**23),  # packed 3-byte, handled below
    "S32LE": ("<i4", 2.0**31),
    "S32BE": (">i4", 2.0**31),
    "F32LE": ("<f4", None),
    "F32BE": (">f4", None),
    "F64LE": ("<f8", None),
}

#: Bytes per sample of each coding.
SAMPLE_WIDTH: dict[str, int] = {
    "S8": 1, "U8": 1, "S16LE": 2, "S16BE": 2, "S24LE": 3, "S32LE": 4, "S32BE": 4,
    "F32LE": 4, "F32BE": 4, "F64LE": 8,
}

#: Container codings that hold raw PCM. Anything else (mp3, opus, ...) is refused.
PCM_CODINGS = {"", "wave", "wav", "raw", "pcm"}

#: Defaults when the recorder gives no rate, channels or coding (no info topic, none in its
#: messages; the paper's recorder: ~22 kHz, mono, S16LE).
DEFAULT_SAMPLE_RATE = 22050
DEFAULT_CHANNELS = 1
DEFAULT_FORMAT = "S16LE"

#: What an audio message's time marks: its buffer's first sample, or the buffer's end.
AudioStamp = Literal["start", "end"]
AUDIO_STAMPS: tuple[AudioStamp, ...] = ("start", "end")

#: Sample rates (Hz) a sound card records: a rate outside is a misreading, refused.
MIN_SAMPLE_RATE = 1000
MAX_SAMPLE_RATE = 768_000

#: The reading is checked (:attr:`AudioAssembler.check`) once the audio messages span this
#: many seconds (or at the end of a shorter stream), before any audio is handed on.
CHECK_SPAN_S = 3.0
#: ... and once this many messages are in (a span of a few messages says little).
CHECK_MESSAGES = 8
#: Payload bytes from the stream's start kept for the check (a few seconds of audio).
CHECK_SAMPLE_BYTES = 1 << 18
#: Once the reading is checked, payload bytes are decoded to their stored form whenever
#: this many are pending (the raw bytes are never all held).
DECODE_BYTES = 1 << 20


@dataclass(frozen=True)
class AudioFormat:
    """How the bytes of the audio messages are laid out.

    Attributes:
        sample_rate: Hz.
        channels: interleaved channel count.
        sample_format: one of SAMPLE_FORMATS (e.g. ``S16LE``).
        source: ``AudioInfo``, ``message`` (each audio message says) or ``options`` (where
            the values came from).
    """

    sample_rate: int
    channels: int
    sample_format: str
    source: str = "options"

    @property
    def frame_bytes(self) -> int:
        return SAMPLE_WIDTH[self.sample_format] * self.channels


def normalize_format_name(name: str) -> str:
    """``s16le`` / ``S16_LE`` / ``float32`` -> canonical names like ``S16LE`` / ``F32LE``."""
    canon = name.strip().upper().replace("_", "").replace("-", "")
    aliases = {"FLOAT32": "F32LE", "FLOAT": "F32LE", "F32": "F32LE", "INT16": "S16LE",
               "S16": "S16LE", "INT32": "S32LE", "S32": "S32LE", "S24": "S24LE",
               "FLOAT64": "F64LE", "F64": "F64LE"}
    return aliases.get(canon, canon)


def format_from_info(
    *, channels: int, sample_rate: int, sample_format: str, coding_format: str, topic: str
) -> AudioFormat:
    """Validate the fields of an ``AudioInfo`` message into an AudioFormat."""
    coding = coding_format.strip().lower()
    if coding not in PCM_CODINGS:
        raise StreamError(
            f"audio on {topic} is coded as {coding_format!r}; only raw PCM ('wave') is supported "
            "(record with audio_capture format:=wave)"
        )
    fmt = normalize_format_name(sample_format or DEFAULT_FORMAT)
    if fmt not in SAMPLE_FORMATS:
        raise StreamError(f"audio on {topic} has unsupported sample format {sample_format!r}; "
                          f"supported: {', '.join(SAMPLE_FORMATS)}")
    return checked_format(int(sample_rate), int(channels), fmt, source="AudioInfo",
                          where=f"audio info on {topic}", blame="; the AudioInfo is wrong")


def checked_format(rate: int, channels: int, coding: str, *, source: str, where: str,
                   blame: str = "") -> AudioFormat:
    """An AudioFormat of a rate (Hz) and channel count a recorder gave, refused when no sound
    card records it (the one check of an info message's or an audio message's own fields).

    Args:
        rate: samples a second a channel, Hz.
        channels: interleaved channels.
        coding: one of SAMPLE_FORMATS.
        source: where the values came from (``AudioInfo``, ``message``), kept in the format.
        where: the start of the message, naming the topic (``audio info on /audio_info``).
        blame: said after the reason (e.g. ``; the AudioInfo is wrong``).

    Raises:
        StreamError: a count below 1, or a rate outside MIN_SAMPLE_RATE..MAX_SAMPLE_RATE.
    """
    if rate < 1 or channels < 1:
        raise StreamError(f"{where}: {source} says sample_rate={rate}, channels={channels}")
    if not MIN_SAMPLE_RATE <= rate <= MAX_SAMPLE_RATE:
        raise StreamError(f"{where}: {source} says sample_rate={rate} Hz, which no sound card "
                          f"records ({rate_range()}){blame}")
    return AudioFormat(rate, channels, coding, source=source)


def rate_range() -> str:
    """The rates a sound card records, for messages."""
    return f"{MIN_SAMPLE_RATE} to {MAX_SAMPLE_RATE} Hz"


#: How each coding is stored (``AudioStream.stored``): numpy dtype (native byte order).
STORED_DTYPES: dict[str, str] = {
    "S8": "i1", "U8": "i1", "S16LE": "i2", "S16BE": "i2", "S24LE": "i4", "S32LE": "i4",
    "S32BE": "i4", "F32LE": "f4", "F32BE": "f4", "F64LE": "f4",
}


def full_scale(sample_format: str) -> float | None:
    """What the stored integers of ``sample_format`` are divided by (None: float)."""
    return 128.0 if sample_format == "U8" else SAMPLE_FORMATS[sample_format][1]


def decode_stored(raw: bytes | npt.NDArray[np.uint8], fmt: AudioFormat
                  ) -> npt.NDArray[np.generic]:
    """Decode interleaved PCM bytes to their stored form, shape (n, channels).

    Integers keep their values in native byte order (``S24LE`` widened to int32, ``U8``
    shifted to int8: ``u - 128``); ``F64LE`` is narrowed to float32 (what every consumer
    reads). A trailing partial frame is dropped (the caller warns).
    ``types.to_float32(stored, full_scale(fmt.sample_format))`` gives :func:`decode_pcm`.
    """
    buf = np.frombuffer(raw, dtype=np.uint8)
    usable = buf.size - buf.size % fmt.frame_bytes
    buf = buf[:usable]
    dtype = SAMPLE_FORMATS[fmt.sample_format][0]
    stored_dtype = np.dtype(STORED_DTYPES[fmt.sample_format])
    if fmt.sample_format == "S24LE":
        b = buf.reshape(-1, 3).astype(np.int32)
        ints = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        values = np.where(ints >= 1 << 23, ints - (1 << 24), ints).astype(stored_dtype)
    elif fmt.sample_format == "U8":
        values = (buf.astype(np.int16) - 128).astype(stored_dtype)
    else:
        values = buf.view(dtype).astype(stored_dtype)
    return values.reshape(-1, fmt.channels)


def decode_pcm(raw: bytes | npt.NDArray[np.uint8], fmt: AudioFormat) -> npt.NDArray[np.float32]:
    """Decode interleaved PCM bytes to float32 samples of shape (n, channels).

    Integer codings are scaled to [-1, 1). A trailing partial frame is dropped (the caller
    warns). ``U8`` is offset binary (128 = silence).
    """
    return to_float32(decode_stored(raw, fmt), full_scale(fmt.sample_format))


def samples_ns(n: int, sample_rate: int) -> int:
    """Duration of ``n`` samples at ``sample_rate`` Hz, in ns rounded half up."""
    return (2 * n * NS_PER_S + sample_rate) // (2 * sample_rate)


def first_sample_ns(t_first_ns: int, n_first: int, sample_rate: int, stamp: AudioStamp) -> int:
    """Time of sample 0 (ns) from the first message's time and its sample count.

    Args:
        t_first_ns: the first audio message's time (receive time or header stamp), ns.
        n_first: samples a channel in that message.
        sample_rate: Hz.
        stamp: ``end``: the time marks the end of the message's buffer, so sample 0 is
            ``n_first / sample_rate`` seconds earlier; ``start``: it marks sample 0.
    """
    return t_first_ns - samples_ns(n_first, sample_rate) if stamp == "end" else t_first_ns


class AudioAssembler:
    """Collects audio message payloads and turns them into one AudioStream.

    Payloads are kept as bytes until the format is known (AudioInfo may arrive after the
    first audio message) and the reading is checked; ``decode_new()`` hands out the samples
    decoded since its last call so a viewer can stream them while the bag is still being read.

    The check (``check``, called once by :meth:`settle`: when the messages span
    :data:`CHECK_SPAN_S` and the format is known, or at the end) sees the first messages'
    times and bytes (:attr:`early`, :attr:`sample`); it may raise (a reading that cannot be
    right), choose the format (:meth:`set_format`), add :attr:`notes` and the :attr:`hint`
    for the duration warning.

    Attributes:
        stamp: what the times given to :meth:`add` mark (see the module docstring); the
            caller may set it until the first :meth:`add`.
        time_source: ``receive`` or ``header``: where those times came from (for reports).
        early: (time ns, payload bytes before the message) of each message until settled.
        notes: warnings about the reading (from the check), reported with the stream.
        hint: what the duration warning suggests (from the check), e.g. options that fit.
        recorder: the recorder family (``bag.audio_sources``), for reports.
    """

    def __init__(self, topic: str, fallback: AudioFormat, *, stamp: AudioStamp = "end",
                 time_source: str = "receive", recorder: str = "audio_common",
                 expect_info: bool = False,
                 check: Callable[[AudioAssembler], None] | None = None) -> None:
        self.topic = topic
        self.recorder = recorder
        self.fallback = fallback
        self.stamp: AudioStamp = stamp
        self.time_source = time_source
        self.expect_info = expect_info
        self.check = check
        self.info_format: AudioFormat | None = None
        self.first_ns: int | None = None
        self.first_bytes = 0
        self.last_ns: int | None = None
        self.n_messages = 0
        self.early: list[tuple[int, int]] = []
        self.settled = False
        self.notes: list[str] = []
        self.hint = ""
        self._received = 0
        self._n_bytes = 0
        self._pending = bytearray()
        # The stored samples decoded so far: rows :_n_decoded of one array, allocated at the
        # first decode for the messages expected (its untouched tail costs no memory) and
        # grown when they were more, so finishing never holds the samples twice.
        self._stored: npt.NDArray[np.generic] | None = None
        self._n_decoded = 0
        self._n_handed = 0  # samples handed out by decode_new
        #: Messages the stream is expected to have (the bag's index), to size the samples.
        self.expected_messages = 0
        self._n_bad = 0  # NaN / Inf samples zeroed
        self.keep = True  # False: samples counted, not kept (``read_bag(keep_audio=False)``)

    @property
    def format(self) -> AudioFormat:
        return self.info_format or self.fallback

    def set_info(self, fmt: AudioFormat) -> None:
        if self.info_format is None:
            self.info_format = fmt

    def set_format(self, fmt: AudioFormat) -> None:
        """Replace the fallback format (the check's choice); only before anything is decoded."""
        assert not self._n_bytes, "the format changes only before the first decode"
        self.fallback = fmt

    @property
    def sample(self) -> bytes:
        """The first payload bytes (at most :data:`CHECK_SAMPLE_BYTES`), before settling."""
        return bytes(self._pending[:CHECK_SAMPLE_BYTES])

    def add(self, t_ns: int, payload: bytes | memoryview | npt.NDArray[np.uint8]) -> None:
        """Add one message's bytes, received (or stamped) at ``t_ns``."""
        if self.first_ns is None:
            self.first_ns = t_ns
            self.first_bytes = len(payload)
        self.last_ns = t_ns
        self.n_messages += 1
        if not self.settled:
            self.early.append((t_ns, self._received))
        self._received += len(payload)
        self._pending += payload.data if isinstance(payload, np.ndarray) else payload
        if not self.settled and self.n_messages >= CHECK_MESSAGES and (
                t_ns - self.first_ns >= CHECK_SPAN_S * NS_PER_S) and (
                self.info_format is not None or not self.expect_info):
            self.settle()
        if self.settled and len(self._pending) >= DECODE_BYTES:
            self._decode_pending()

    def settle(self) -> None:
        """Check the reading now (once; nothing is decoded before). Raises what the check
        raises."""
        if self.settled or self.first_ns is None:
            return
        self.settled = True
        if self.check is not None:
            self.check(self)
        self.early = []

    @property
    def t0_ns(self) -> int | None:
        """Time of sample 0 (ns) under :attr:`stamp` and the current format; None before any
        message."""
        if self.first_ns is None:
            return None
        fmt = self.format
        return first_sample_ns(self.first_ns, self.first_bytes // fmt.frame_bytes,
                               fmt.sample_rate, self.stamp)

    def _decode_pending(self) -> None:
        """Decode the complete frames pending into their stored form (NaN / Inf zeroed)."""
        fmt = self.format
        usable = len(self._pending) - len(self._pending) % fmt.frame_bytes
        if not usable:
            return
        with memoryview(self._pending) as view, view[:usable] as head:
            block = decode_stored(np.frombuffer(head, np.uint8), fmt)
        self._n_bytes += usable
        del self._pending[:usable]
        if block.dtype.kind == "f":
            bad = ~np.isfinite(block)
            if bad.any():
                self._n_bad += int(bad.sum())
                block[bad] = 0.0
        if self.keep:
            self._append(block, self.first_bytes // fmt.frame_bytes)
        self._n_decoded += block.shape[0]

    def _append(self, block: npt.NDArray[np.generic], per_message: int) -> None:
        """Copy ``block`` after the samples stored (``per_message``: samples a message)."""
        stored, n, k = self._stored, self._n_decoded, block.shape[0]
        if stored is None or n + k > stored.shape[0]:
            rows = max(n + k, self.expected_messages * per_message + per_message,
                       2 * stored.shape[0] if stored is not None else 0)
            grown = np.empty((rows, block.shape[1]), block.dtype)
            if stored is not None:
                grown[:n] = stored[:n]
            self._stored = stored = grown
        stored[n:n + k] = block

    def decode_new(self) -> tuple[int, npt.NDArray[np.float32]]:
        """Decode complete frames received since the last call (settling the reading first).

        Returns (index of the first new sample, float32 samples of shape (k, channels)).
        """
        self.settle()
        self._decode_pending()
        fmt = self.format
        start, self._n_handed = self._n_handed, self._n_decoded
        if self._stored is None or not self.keep:
            return start, np.zeros((0, fmt.channels), np.float32)
        return start, to_float32(self._stored[start:self._n_decoded],
                                 full_scale(fmt.sample_format))

    def finish(self) -> AudioStream | None:
        """The whole stream, with warnings for NaN/Inf, partial frames and duration mismatch."""
        if self.first_ns is None:
            return None
        self.settle()
        self._decode_pending()
        fmt = self.format
        warnings: list[str] = list(self.notes)
        if self._pending:
            warnings.append(f"{self.topic}: dropped {len(self._pending)} trailing bytes that do "
                            f"not fill a {fmt.frame_bytes}-byte frame")
        dtype = np.dtype(STORED_DTYPES[fmt.sample_format])
        n = self._n_decoded
        if self.keep and self._stored is not None:
            samples = self._stored[:n]
            if 2 * n < self._stored.shape[0]:  # far fewer than expected: not the big array
                samples = samples.copy()
        else:
            samples = np.broadcast_to(np.zeros((1, fmt.channels), dtype), (n, fmt.channels))
        self._stored = None
        if self._n_bad:
            warnings.append(f"{self.topic}: {self._n_bad} NaN/Inf samples were set to zero")
        t0_ns = self.t0_ns
        assert t0_ns is not None
        stream = AudioStream(stored=samples, full_scale=full_scale(fmt.sample_format),
                             sample_rate=fmt.sample_rate, format=fmt.sample_format,
                             t0_ns=t0_ns, topic=self.topic, warnings=warnings,
                             time_source=self.time_source, stamp=self.stamp,
                             recorder=self.recorder, kept=self.keep)
        self._check_duration(stream)
        return stream

    def _check_duration(self, stream: AudioStream) -> None:
        # The messages span (n-1) message periods; add one message's worth of audio.
        assert self.first_ns is not None and self.last_ns is not None
        if self.n_messages < 2:
            return
        per_msg_s = stream.duration_s / self.n_messages
        span_s = (self.last_ns - self.first_ns) / NS_PER_S + per_msg_s
        if span_s <= 0 or abs(stream.duration_s - span_s) <= 0.05 * span_s:
            return
        fmt = self.format
        hint = f"; {self.hint}" if self.hint else ""
        stream.warnings.append(
            f"{self.topic}: decoded audio lasts {stream.duration_s:.2f} s but its messages span "
            f"{span_s:.2f} s at {fmt.sample_rate} Hz x {fmt.channels} ch {fmt.sample_format}{hint}"
        )

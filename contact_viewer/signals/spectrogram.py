"""The one short-time spectrum of the package: power spectrogram, mel filters, mel spectrogram.

The viewer's mel spectrogram and the model's handcrafted features share :func:`power_blocks`
(centred, zero-padded frames, periodic Hann window: ``librosa.stft``'s defaults) and
:func:`mel_filterbank` (``librosa.filters.mel``'s Slaney filters); the tests check both
against librosa.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class MelSpectrogram:
    """A mel spectrogram in dB.

    Attributes:
        db: shape (n_mels, n_frames), float32, dB relative to the loudest bin (<= 0).
        hop_s: seconds between frames; frame i is centred at ``i * hop_s``.
        sample_rate: Hz of the signal it came from.
    """

    db: npt.NDArray[np.float32]
    hop_s: float
    sample_rate: float

    @property
    def n_frames(self) -> int:
        return int(self.db.shape[1])


#: STFT frames transformed at once. The windowed frames and the FFT's output are
#: temporaries of each block: at the peak of a long bag's reading, tracemalloc found about
#: 100 MB of them with 4096 frames, 25 MB with 1024 (with numpy's float64 FFT).
BLOCK_FRAMES = 1024
#: STFT frames from this index on are transformed by scipy's FFT, those before it by
#: numpy's. scipy's works in float32 (numpy's in float64, cast back): 2.8 ms against 8.9 ms
#: a block of 1024 frames of 1024 samples, and half the temporaries; but importing
#: ``scipy.fft`` costs about 0.19 s (the 15 s bag's view: 0.69 -> 0.88 s), repaid after
#: some 30 blocks. So a take's first 32 blocks (6 min at 22.05 kHz and a hop of 256) go
#: through numpy and a short take never imports scipy. The rule is by frame, so a frame's
#: spectrum is the same bits whichever function computes it.
FAST_FFT_FROM_FRAME = 32 * BLOCK_FRAMES


def hz_to_mel(hz: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Slaney mel scale (librosa's default, ``htk=False``): linear below 1 kHz, log above."""
    f = np.asarray(hz, dtype=np.float64)
    linear = f / (200.0 / 3)
    log_part = 15.0 + np.log(np.maximum(f, 1e-10) / 1000.0) / (np.log(6.4) / 27.0)
    return np.where(f >= 1000.0, log_part, linear)


def mel_to_hz(mels: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Inverse of :func:`hz_to_mel`."""
    m = np.asarray(mels, dtype=np.float64)
    linear = m * (200.0 / 3)
    log_part = 1000.0 * np.exp((np.log(6.4) / 27.0) * (m - 15.0))
    return np.where(m >= 15.0, log_part, linear)


def mel_filterbank(*, sr: float, n_fft: int, n_mels: int = 128, fmin: float = 0.0,
                   fmax: float | None = None) -> npt.NDArray[np.float32]:
    """Triangular mel filters, shape (n_mels, 1 + n_fft // 2), Slaney area normalisation.

    Equal to ``librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=n_mels, fmin=fmin, fmax=fmax)``
    (checked in tests), without importing librosa's scipy.signal / numba stack.
    """
    fmax = sr / 2 if fmax is None else fmax
    fft_freqs = np.fft.rfftfreq(n_fft, d=1.0 / sr)
    mel_f = mel_to_hz(np.linspace(hz_to_mel(fmin), hz_to_mel(fmax), n_mels + 2))
    fdiff = np.diff(mel_f)
    ramps = mel_f[:, None] - fft_freqs[None, :]
    lower = -ramps[:-2] / fdiff[:-1, None]
    upper = ramps[2:] / fdiff[1:, None]
    weights = np.maximum(0.0, np.minimum(lower, upper))
    weights *= (2.0 / (mel_f[2:] - mel_f[:-2]))[:, None]
    return weights.astype(np.float32)


def power_to_db(power: npt.NDArray[np.floating], *, top_db: float = 80.0,
                amin: float = 1e-10) -> npt.NDArray[np.float32]:
    """10 log10(power / max(power)), floored at ``-top_db`` (librosa's ``ref=np.max``)."""
    db = 10.0 * np.log10(np.maximum(power, amin))
    db -= db.max(initial=10.0 * np.log10(amin))
    floored: npt.NDArray[np.float32] = np.maximum(db, -top_db).astype(np.float32)
    return floored


def stft_frames(n: int, *, n_fft: int, hop_length: int) -> int:
    """Frames :func:`power_blocks` gives for ``n`` samples."""
    return 1 + (max(n + 2 * (n_fft // 2), n_fft) - n_fft) // hop_length


@runtime_checkable
class SampleSource(Protocol):
    """Mono samples read on demand (a long signal never held whole as float32)."""

    def __len__(self) -> int:
        """Samples in the signal."""
        ...

    def read(self, start: int, stop: int) -> npt.NDArray[np.float32]:
        """Samples ``start .. stop - 1`` (0 <= start <= stop <= len), float32, shape (k,)."""
        ...


def power_blocks(y: npt.NDArray[np.floating] | SampleSource, *, n_fft: int, hop_length: int,
                 block_frames: int = BLOCK_FRAMES) -> Iterator[tuple[int, npt.NDArray[np.float32]]]:
    """Power spectrum |STFT|^2 of ``y`` in blocks of at most ``block_frames`` frames.

    Frame ``t`` is centred on sample ``t * hop_length`` (``y`` zero-padded by ``n_fft // 2``
    on both sides, and to one FFT when shorter), periodic Hann window, ``1 + len(y) //
    hop_length`` frames (one FFT's worth for very short ``y``), as ``librosa.stft(y,
    n_fft=n_fft, hop_length=hop_length)``.

    ``y`` is an array or a :class:`SampleSource` (read a block's stretch at a time).

    Yields:
        (index of the block's first frame, power of shape (frames in block, 1 + n_fft // 2),
        float32, signal units squared).
    """
    source = y if isinstance(y, SampleSource) else _ArraySource(y)
    n = len(source)
    pad = n_fft // 2
    n_frames = stft_frames(n, n_fft=n_fft, hop_length=hop_length)
    window = _hann(n_fft)
    for start in range(0, n_frames, block_frames):
        count = min(block_frames, n_frames - start)
        # The block's stretch of the zero-padded signal (never the whole signal padded).
        piece = _padded(source, start * hop_length - pad, (count - 1) * hop_length + n_fft)
        frames = np.lib.stride_tricks.sliding_window_view(piece, n_fft)[::hop_length]
        yield start, _power(frames, window, np.arange(start, start + count))


def power_frames(y: npt.NDArray[np.floating] | SampleSource, frames: npt.NDArray[np.int64], *,
                 n_fft: int, hop_length: int) -> npt.NDArray[np.float32]:
    """The power spectra of the frames ``frames`` (indices, any order) of ``y``: the rows of
    :func:`power_blocks` for those frames, to the bit, shape (len(frames), 1 + n_fft // 2),
    float32; only their samples are read."""
    source = y if isinstance(y, SampleSource) else _ArraySource(y)
    pad = n_fft // 2
    pieces = np.zeros((frames.size, n_fft), np.float32)
    for row, t in enumerate(frames.tolist()):
        pieces[row] = _padded(source, t * hop_length - pad, n_fft)
    return _power(pieces, _hann(n_fft), frames)


def _padded(source: SampleSource, lo: int, size: int) -> npt.NDArray[np.float32]:
    """Samples ``lo .. lo + size - 1`` of the signal zero-padded on both sides (the frames'
    stretch: ``lo`` may be negative, the end past the signal)."""
    piece = np.zeros(size, np.float32)
    a, b = max(lo, 0), min(lo + size, len(source))
    if b > a:
        piece[a - lo:b - lo] = source.read(a, b)
    return piece


class _ArraySource:
    """A float32 array as a :class:`SampleSource`."""

    def __init__(self, y: npt.NDArray[np.floating]) -> None:
        self.y = np.asarray(y, dtype=np.float32).reshape(-1)

    def __len__(self) -> int:
        return int(self.y.size)

    def read(self, start: int, stop: int) -> npt.NDArray[np.float32]:
        return self.y[start:stop]


def _hann(n_fft: int) -> npt.NDArray[np.float32]:
    """Periodic Hann window of ``n_fft`` samples (``librosa.stft``'s)."""
    return (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n_fft) / n_fft)).astype(np.float32)


def _power(frames: npt.NDArray[np.float32], window: npt.NDArray[np.float32],
           index: npt.NDArray[np.int64]) -> npt.NDArray[np.float32]:
    """|rfft|^2 of each windowed frame (rows; ``index``: each row's frame index), float32,
    shape (frames, 1 + n_fft // 2); each row by the FFT :data:`FAST_FFT_FROM_FRAME` gives
    its frame."""
    fast = np.asarray(index) >= FAST_FFT_FROM_FRAME
    if not fast.any():
        return _power_numpy(frames, window)
    if fast.all():
        return _power_scipy(frames, window)
    power = np.empty((len(frames), frames.shape[1] // 2 + 1), np.float32)
    power[fast] = _power_scipy(frames[fast], window)
    power[~fast] = _power_numpy(frames[~fast], window)
    return power


def _power_numpy(frames: npt.NDArray[np.float32], window: npt.NDArray[np.float32]
                 ) -> npt.NDArray[np.float32]:
    return _squared(np.fft.rfft(frames * window, axis=1))


def _power_scipy(frames: npt.NDArray[np.float32], window: npt.NDArray[np.float32]
                 ) -> npt.NDArray[np.float32]:
    import scipy.fft

    return _squared(scipy.fft.rfft(frames * window, axis=1, overwrite_x=True))


def _squared(spectrum: npt.NDArray[np.complexfloating]) -> npt.NDArray[np.float32]:
    power: npt.NDArray[np.float32] = (spectrum.real**2 + spectrum.imag**2).astype(np.float32)
    return power


def power_spectrogram(y: npt.NDArray[np.floating], *, n_fft: int,
                      hop_length: int) -> npt.NDArray[np.float32]:
    """Power spectrogram |STFT|^2 of ``y``, shape (1 + n_fft // 2, frames), float32, signal
    units squared; frames as :func:`power_blocks` (``librosa.stft``'s)."""
    blocks = [p for _, p in power_blocks(y, n_fft=n_fft, hop_length=hop_length)]
    return np.ascontiguousarray(np.concatenate(blocks, axis=0).T)


class MelStream:
    """Mel power spectrogram of a signal handed over in consecutive blocks of any length.

    Frames as :func:`power_blocks` (centred, zero-padded, periodic Hann), computed in the
    same batches of ``block_frames`` frames, so the columns are bit for bit those of
    :func:`mel_spectrogram` before its dB step; at most one batch's samples are held.

    Args:
        sr: sample rate, Hz.
        n_mels: mel bands.
        n_fft: FFT size, samples.
        hop_length: hop, samples.
        block_frames: frames transformed at once.
    """

    def __init__(self, sr: float, *, n_mels: int = 128, n_fft: int = 1024,
                 hop_length: int = 256, block_frames: int = BLOCK_FRAMES) -> None:
        self.sr, self.n_mels, self.n_fft, self.hop_length = sr, n_mels, n_fft, hop_length
        self.block_frames = block_frames
        self.filters = mel_filterbank(sr=sr, n_fft=n_fft, n_mels=n_mels)
        self._window = _hann(n_fft)
        # The padded samples from frame _next on, in pieces joined only when a batch is
        # complete (joining at every push copied the waiting samples again each time); a
        # tuple replaced, never changed, so a shallow copy of the stream keeps its state.
        self._pieces: tuple[npt.NDArray[np.float32], ...] = (np.zeros(n_fft // 2, np.float32),)
        self._held = n_fft // 2  # samples in _pieces
        self._next = 0  # the next frame to give
        self.n_samples = 0

    @property
    def hop_s(self) -> float:
        """Seconds between frames."""
        return self.hop_length / self.sr

    def push(self, y: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """Add the next samples (shape (k,)); returns the mel power of the whole batches of
        frames they complete, shape (n_mels, frames), float32 (signal units squared)."""
        y32 = np.asarray(y, dtype=np.float32).reshape(-1)
        self.n_samples += y32.size
        self._pieces += (y32,)
        self._held += y32.size
        hop, batch = self.hop_length, self.block_frames
        span = (batch - 1) * hop + self.n_fft  # samples a whole batch covers
        n_batches = max(0, (self._held - span) // (batch * hop) + 1)
        return self._emit(n_batches * batch)

    def finish(self) -> npt.NDArray[np.float32]:
        """The last frames (reaching into the trailing zero padding), as :meth:`push`."""
        pad = self.n_fft // 2
        tail = np.zeros(max(pad, self.n_fft - pad - self.n_samples), np.float32)
        self._pieces += (tail,)
        self._held += tail.size
        total = stft_frames(self.n_samples, n_fft=self.n_fft, hop_length=self.hop_length)
        return self._emit(total - self._next)

    def spectrogram(self, columns: Sequence[npt.NDArray[np.float32]], *,
                    top_db: float = 80.0) -> MelSpectrogram:
        """The spectrogram in dB of the columns :meth:`push` and :meth:`finish` gave, in order
        (dB relative to their loudest bin, floored at ``-top_db``)."""
        mel = np.concatenate(columns, axis=1) if len(columns) != 1 else columns[0]
        return MelSpectrogram(db=power_to_db(mel, top_db=top_db), hop_s=self.hop_s,
                              sample_rate=self.sr)

    def _emit(self, n_frames: int) -> npt.NDArray[np.float32]:
        mel = np.empty((self.n_mels, n_frames), dtype=np.float32)
        if n_frames:
            buffer = (np.concatenate(self._pieces) if len(self._pieces) > 1
                      else self._pieces[0])
            frames = np.lib.stride_tricks.sliding_window_view(buffer, self.n_fft)[
                ::self.hop_length]
            for start in range(0, n_frames, self.block_frames):
                rows = frames[start:start + self.block_frames]
                first = self._next + start
                power = _power(rows, self._window, np.arange(first, first + len(rows)))
                mel[:, start:start + power.shape[0]] = self.filters @ power.T
            self._next += n_frames
            rest = buffer[n_frames * self.hop_length:].copy()
            self._pieces, self._held = (rest,), rest.size
        return mel


def mel_spectrogram(y: npt.NDArray[np.floating], sr: float, *, n_mels: int = 128,
                    n_fft: int = 1024, hop_length: int = 256, top_db: float = 80.0,
                    block_frames: int = BLOCK_FRAMES) -> MelSpectrogram:
    """Mel power spectrogram of ``y`` in dB, ``n_mels`` bands up to sr / 2.

    Same values as ``librosa.power_to_db(librosa.feature.melspectrogram(y=y, sr=sr,
    n_fft=n_fft, hop_length=hop_length, n_mels=n_mels), ref=np.max)`` (centred, zero-padded
    frames, periodic Hann window), computed in blocks of ``block_frames`` frames so an
    hour of audio never holds its whole complex STFT in memory (:class:`MelStream`; a
    signal given in blocks: :func:`mel_spectrogram_blocks`).

    Args:
        y: mono signal, shape (n,).
        sr: sample rate, Hz.
        n_mels: mel bands (the paper uses 128).
        n_fft: FFT size, samples.
        hop_length: hop, samples.
        top_db: dynamic range kept below the peak, dB.
    """
    return mel_spectrogram_blocks([y], sr, n_mels=n_mels, n_fft=n_fft, hop_length=hop_length,
                                  top_db=top_db, block_frames=block_frames)


def mel_spectrogram_blocks(blocks: Iterable[npt.NDArray[np.floating]], sr: float, *,
                           n_mels: int = 128, n_fft: int = 1024, hop_length: int = 256,
                           top_db: float = 80.0, block_frames: int = BLOCK_FRAMES) -> MelSpectrogram:
    """:func:`mel_spectrogram` of the signal made of ``blocks`` (consecutive pieces, shape
    (k,)), the samples streamed (:class:`MelStream`); the mel columns (n_mels float32 a
    hop: 44 KB a second at 22.05 kHz, 128 mels) are held whole for the dB step."""
    stream = MelStream(sr, n_mels=n_mels, n_fft=n_fft, hop_length=hop_length,
                       block_frames=block_frames)
    parts = [stream.push(block) for block in blocks]
    parts.append(stream.finish())
    return stream.spectrogram(parts, top_db=top_db)


def to_uint8(db: npt.NDArray[np.float32], *, top_db: float = 80.0) -> npt.NDArray[np.uint8]:
    """Map dB values in [-top_db, 0] to 0..255 with low frequencies at the bottom row."""
    scaled = np.clip((db + top_db) / top_db, 0.0, 1.0) * 255.0
    return np.ascontiguousarray(scaled[::-1].astype(np.uint8))


def downsample_frames(db: npt.NDArray[np.float32], max_frames: int) -> npt.NDArray[np.float32]:
    """Average groups of time frames so at most ``max_frames`` columns remain."""
    n = db.shape[1]
    if n <= max_frames:
        return db
    factor = int(np.ceil(n / max_frames))
    usable = n - n % factor
    head = db[:, :usable].reshape(db.shape[0], -1, factor).mean(axis=2)
    if usable == n:
        whole: npt.NDArray[np.float32] = head.astype(np.float32)
        return whole
    tail = db[:, usable:].mean(axis=1, keepdims=True)
    return np.concatenate([head, tail], axis=1).astype(np.float32)

"""The one short-time spectrum of the package: power spectrogram, mel filters, mel spectrogram.

The viewer's mel spectrogram and the model's handcrafted features share :func:`power_blocks`
(centred, zero-padded frames, periodic Hann window: ``librosa.stft``'s defaults) and
:func:`mel_filterbank` (``librosa.filters.mel``'s Slaney filters); the tests check both
against librosa.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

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


def power_blocks(y: npt.NDArray[np.floating], *, n_fft: int, hop_length: int,
                 block_frames: int = 4096) -> Iterator[tuple[int, npt.NDArray[np.float32]]]:
    """Power spectrum |STFT|^2 of ``y`` in blocks of at most ``block_frames`` frames.

    Frame ``t`` is centred on sample ``t * hop_length`` (``y`` zero-padded by ``n_fft // 2``
    on both sides, and to one FFT when shorter), periodic Hann window, ``1 + len(y) //
    hop_length`` frames (one FFT's worth for very short ``y``), as ``librosa.stft(y,
    n_fft=n_fft, hop_length=hop_length)``.

    Yields:
        (index of the block's first frame, power of shape (frames in block, 1 + n_fft // 2),
        float32, signal units squared).
    """
    y32 = np.asarray(y, dtype=np.float32)
    pad = n_fft // 2
    padded = np.pad(y32, (pad, max(pad, n_fft - pad - y32.size)))
    n_frames = stft_frames(y32.size, n_fft=n_fft, hop_length=hop_length)
    window = (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n_fft) / n_fft)).astype(np.float32)
    frames = np.lib.stride_tricks.sliding_window_view(padded, n_fft)[::hop_length]
    for start in range(0, n_frames, block_frames):
        spectrum = np.fft.rfft(frames[start:start + block_frames] * window, axis=1)
        yield start, (spectrum.real**2 + spectrum.imag**2).astype(np.float32)


def power_spectrogram(y: npt.NDArray[np.floating], *, n_fft: int,
                      hop_length: int) -> npt.NDArray[np.float32]:
    """Power spectrogram |STFT|^2 of ``y``, shape (1 + n_fft // 2, frames), float32, signal
    units squared; frames as :func:`power_blocks` (``librosa.stft``'s)."""
    blocks = [p for _, p in power_blocks(y, n_fft=n_fft, hop_length=hop_length)]
    return np.ascontiguousarray(np.concatenate(blocks, axis=0).T)


def mel_spectrogram(y: npt.NDArray[np.floating], sr: float, *, n_mels: int = 128,
                    n_fft: int = 1024, hop_length: int = 256, top_db: float = 80.0,
                    block_frames: int = 4096) -> MelSpectrogram:
    """Mel power spectrogram of ``y`` in dB, ``n_mels`` bands up to sr / 2.

    Same values as ``librosa.power_to_db(librosa.feature.melspectrogram(y=y, sr=sr,
    n_fft=n_fft, hop_length=hop_length, n_mels=n_mels), ref=np.max)`` (centred, zero-padded
    frames, periodic Hann window), computed in blocks of ``block_frames`` frames so an
    hour of audio never holds its whole complex STFT in memory.

    Args:
        y: mono signal, shape (n,).
        sr: sample rate, Hz.
        n_mels: mel bands (the paper uses 128).
        n_fft: FFT size, samples.
        hop_length: hop, samples.
        top_db: dynamic range kept below the peak, dB.
    """
    filters = mel_filterbank(sr=sr, n_fft=n_fft, n_mels=n_mels)
    mel = np.empty((n_mels, stft_frames(len(y), n_fft=n_fft, hop_length=hop_length)),
                   dtype=np.float32)
    for start, power in power_blocks(y, n_fft=n_fft, hop_length=hop_length,
                                     block_frames=block_frames):
        mel[:, start:start + power.shape[0]] = filters @ power.T
    return MelSpectrogram(db=power_to_db(mel, top_db=top_db), hop_s=hop_length / sr,
                          sample_rate=sr)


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

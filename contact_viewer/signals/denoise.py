"""Denoising a contact-mic recording, in one of three explicit modes.

* ``reference``: stationary spectral gating against a noise reference (a recording of the
  embodiment's noise alone, e.g. the robot's motors), the method of Sainburg et al. (2020)
  that the paper cites and that ``noisereduce.reduce_noise(stationary=True, y_noise=...)``
  implements. :func:`spectral_gate` is that algorithm in numpy (noisereduce imports torch
  when it is installed, ~3 s): the reference's STFT gives, per frequency bin, the mean and
  standard deviation of its level in dB; a bin of the signal passes where its level exceeds
  ``mean + n_std * std``, the binary mask is smoothed over ``freq_smooth_hz`` and
  ``time_smooth_ms`` (triangular kernels, as noisereduce does) and applied to the STFT, which
  is inverted by overlap-add. A steady hum in the reference is removed; a different
  reference gives a different result.
* ``adaptive``: noisereduce's non-stationary gating, which estimates the noise floor from the
  signal itself (a 2 s time constant) and uses no reference. This is what the authors' scripts
  ran (``stationary=False``): noisereduce ignores ``y_noise`` in that mode.
* ``off``: no denoising.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final, Literal, get_args

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ConfigError, check_parameters, one_of

DenoiseMode = Literal["off", "reference", "adaptive"]

#: The three modes, in the order ``--help`` lists them.
DENOISE_MODES: Final[tuple[str, ...]] = get_args(DenoiseMode)

#: Frames of STFT processed at once (bounds memory on long recordings).
_BLOCK_FRAMES: Final = 2048


def load_noise_reference(path: Path, sr: int) -> npt.NDArray[np.float32]:
    """Read a noise reference WAV as mono float32 at ``sr`` Hz (resampled if needed)."""
    import soundfile

    from contact_viewer.signals.resample import resample

    try:
        data, file_sr = soundfile.read(str(path), dtype="float32", always_2d=True)
    except (OSError, RuntimeError) as err:
        raise ConfigError(f"cannot read noise reference: {err}", path=path) from err
    mono = data.mean(axis=1)
    if mono.size == 0:
        raise ConfigError("noise reference is empty", path=path)
    if file_sr != sr:
        mono = resample(mono, file_sr, sr)
    return np.ascontiguousarray(mono, dtype=np.float32)


def _triangle(half_width: int) -> npt.NDArray[np.float64]:
    """noisereduce's smoothing ramp: 2 * half_width + 1 taps rising to 1 and back."""
    ramp = np.concatenate([np.linspace(0, 1, half_width + 1, endpoint=False),
                           np.linspace(1, 0, half_width + 2)])[1:-1]
    return np.asarray(ramp, dtype=np.float64)


def _smooth_axis(x: npt.NDArray[np.float64], taps: npt.NDArray[np.float64], axis: int
                 ) -> npt.NDArray[np.float64]:
    """Convolve ``x`` with ``taps`` along ``axis`` ("same" size, zeros beyond the edges)."""
    if taps.size <= 1:
        return x
    half = taps.size // 2
    out = np.zeros_like(x)
    n = x.shape[axis]
    for k, w in enumerate(taps):
        shift = k - half  # out[i] += w * x[i - shift]
        if abs(shift) >= n:
            continue
        dst = [slice(None)] * x.ndim
        src = [slice(None)] * x.ndim
        dst[axis] = slice(max(0, shift), n + min(0, shift))
        src[axis] = slice(max(0, -shift), n - max(0, shift))
        out[tuple(dst)] += w * x[tuple(src)]
    return out


def _frames_stft(padded: npt.NDArray[np.float64], first: int, count: int, n_fft: int, hop: int,
                 window: npt.NDArray[np.float64]) -> npt.NDArray[np.complex128]:
    """STFT frames ``first .. first + count - 1`` of ``padded``, shape (n_fft // 2 + 1, count)."""
    idx = (first + np.arange(count))[:, None] * hop + np.arange(n_fft)[None, :]
    return np.fft.rfft(padded[idx] * window, axis=1).T


def _overlap_add(out: npt.NDArray[np.float64], frames: npt.NDArray[np.float64], first: int,
                 hop: int) -> None:
    """Add ``frames`` (count, n_fft), frame f starting at sample ``(first + f) * hop``, to out."""
    count, n_fft = frames.shape
    pieces = -(-n_fft // hop)
    padded = np.zeros((count, pieces * hop))
    padded[:, :n_fft] = frames
    for j in range(pieces):
        start = (first + j) * hop
        out[start:start + count * hop] += padded[:, j * hop:(j + 1) * hop].reshape(-1)


def _level_db(spec: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
    return np.asarray(20.0 * np.log10(np.abs(spec) + 1e-12), dtype=np.float64)


def spectral_gate(
    y: npt.NDArray[np.floating],
    sr: float,
    noise: npt.NDArray[np.floating],
    *,
    n_fft: int = 1024,
    hop_length: int = 256,
    n_std: float = 1.5,
    freq_smooth_hz: float = 500.0,
    time_smooth_ms: float = 50.0,
    prop_decrease: float = 1.0,
    block_frames: int = _BLOCK_FRAMES,
) -> npt.NDArray[np.float32]:
    """Stationary spectral gating of ``y`` against the spectrum of ``noise``.

    Args:
        y: mono signal, shape (n,), any float scale.
        sr: sample rate of ``y`` and ``noise``, Hz.
        noise: the noise alone (same embodiment, same scale), shape (m,), at least one
            sample; it is zero-padded to ``n_fft`` when shorter.
        n_fft: STFT frame, samples (Hann window of the same length).
        hop_length: STFT hop, samples.
        n_std: a bin passes where its level exceeds the reference's mean level in that
            bin by more than ``n_std`` of its standard deviations (dB).
        freq_smooth_hz: the mask is smoothed over about this many Hz (noisereduce's
            convention: ``int(freq_smooth_hz / (sr / (n_fft / 2)))`` bins each side).
        time_smooth_ms: and over about this many milliseconds (frames each side).
        prop_decrease: 1 removes gated bins completely, 0 leaves the signal unchanged.
        block_frames: STFT frames processed at once (memory; the result does not depend
            on it).

    Returns:
        The gated signal, float32, shape (n,).

    Raises:
        ParameterError: an empty noise reference or a parameter out of range.

    Defaults are noisereduce 3's (``n_fft=1024``, hop ``n_fft // 4``, ``n_std_thresh_stationary
    = 1.5``, 500 Hz, 50 ms).
    """
    y64 = np.asarray(y, dtype=np.float64).reshape(-1)
    ref = np.asarray(noise, dtype=np.float64).reshape(-1)
    check_parameters([
        ("noise reference samples", ref.size, ref.size >= 1, ">= 1"),
        ("n_fft", n_fft, n_fft >= 2, "an integer >= 2 (samples)"),
        ("hop_length", hop_length, 1 <= hop_length <= n_fft, "in [1, n_fft] (samples)"),
        ("block_frames", block_frames, block_frames >= 1, ">= 1"),
        ("prop_decrease", prop_decrease, 0.0 <= prop_decrease <= 1.0, "in [0, 1]"),
    ])
    if y64.size == 0:
        return np.zeros(0, np.float32)
    window = np.hanning(n_fft + 1)[:-1]  # periodic Hann: overlap-adds to a constant
    half = n_fft // 2

    # The reference's level statistics per frequency bin.
    ref_pad = np.pad(ref, (half, half + max(0, n_fft - ref.size)))
    n_ref = 1 + (ref_pad.size - n_fft) // hop_length
    ref_db = np.empty((half + 1, n_ref))
    for first in range(0, n_ref, block_frames):
        count = min(block_frames, n_ref - first)
        ref_db[:, first:first + count] = _level_db(
            _frames_stft(ref_pad, first, count, n_fft, hop_length, window))
    threshold = (ref_db.mean(axis=1) + n_std * ref_db.std(axis=1))[:, None]

    freq_taps = _triangle(max(1, int(freq_smooth_hz / (sr / (n_fft / 2)))))
    time_taps = _triangle(max(1, int(time_smooth_ms / (hop_length / sr * 1000.0))))
    margin = time_taps.size // 2

    # Frames centred on sample i * hop_length, zero padding beyond both ends.
    n = y64.size
    n_frames = 1 + n // hop_length
    padded = np.pad(y64, (half, half + n_fft))
    out = np.zeros(padded.size)
    norm = np.zeros(padded.size)
    win_sq = window * window
    for first in range(0, n_frames, block_frames):
        count = min(block_frames, n_frames - first)
        lo = max(0, first - margin)
        hi = min(n_frames, first + count + margin)
        spec = _frames_stft(padded, lo, hi - lo, n_fft, hop_length, window)
        passed = (_level_db(spec) > threshold).astype(np.float64)
        mask = prop_decrease * passed + (1.0 - prop_decrease)
        mask = _smooth_axis(_smooth_axis(mask, freq_taps, 0), time_taps, 1)
        # Divide by the kernel weight inside the STFT (not zeros beyond its edges), so a
        # mask of ones stays ones at the lowest and highest bins and at the signal's ends.
        weight = np.outer(_smooth_axis(np.ones(half + 1), freq_taps, 0),
                          _smooth_axis(np.ones(hi - lo), time_taps, 0))
        mask /= weight
        keep = slice(first - lo, first - lo + count)
        frames = np.fft.irfft(spec[:, keep] * mask[:, keep], n=n_fft, axis=0).T * window
        _overlap_add(out, frames, first, hop_length)
        _overlap_add(norm, np.broadcast_to(win_sq, frames.shape), first, hop_length)
    body = slice(half, half + n)
    gated = out[body] / np.maximum(norm[body], 1e-12)
    return gated.astype(np.float32)


def denoise(y: npt.NDArray[np.floating], sr: int, noise: npt.NDArray[np.floating] | None,
            *, mode: DenoiseMode = "reference") -> npt.NDArray[np.float32]:
    """Denoise a mono signal ``y`` (Hz ``sr``) in ``mode``.

    Args:
        y: mono samples, shape (n,).
        sr: sample rate, Hz.
        noise: the noise reference at ``sr`` (needed by ``reference``, unused by the others).
        mode: ``reference`` (:func:`spectral_gate` against ``noise``), ``adaptive``
            (noisereduce non-stationary, no reference), or ``off`` (a float32 copy).

    Returns:
        float32, shape (n,).
    """
    check_parameters([("denoise mode", mode, mode in DENOISE_MODES, one_of(DENOISE_MODES))])
    if mode == "reference":
        if noise is None:
            raise ConfigError("denoise mode 'reference' needs a noise reference")
        return spectral_gate(y, sr, noise)
    if mode == "adaptive":
        import noisereduce

        out = noisereduce.reduce_noise(y=np.asarray(y, np.float32), sr=sr, stationary=False,
                                       prop_decrease=1.0)
        return np.asarray(out, dtype=np.float32)
    return np.array(y, dtype=np.float32)  # off

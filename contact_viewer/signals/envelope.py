"""RMS envelope of a signal, the E(t) of the paper's segmentation.

librosa's ``feature.rms`` computes the same values, but importing librosa's feature stack
pulls in scipy.signal and numba (~2.4 s here), more than the viewer's whole start-up budget.
This numpy version is checked against librosa in tests/signals/test_envelope.py.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def rms(y: npt.NDArray[np.floating], *, frame_length: int = 512, hop_length: int = 128
        ) -> npt.NDArray[np.float32]:
    """Frame-wise RMS, equal to ``librosa.feature.rms(y=y, center=True, pad_mode="constant")[0]``.

    Frame i is centred on sample ``i * hop_length`` (the signal is zero-padded by
    ``frame_length // 2`` at both ends). Returns shape (1 + n // hop_length,), float32.
    """
    y32 = np.asarray(y, dtype=np.float32)
    if y32.size == 0:
        return np.zeros(0, np.float32)
    pad = frame_length // 2
    padded = np.pad(y32, (pad, pad))
    # Mean power over each frame via a cumulative sum: O(n), no frame copies.
    power = np.concatenate(([0.0], np.cumsum(padded.astype(np.float64) ** 2)))
    n_frames = 1 + (padded.size - frame_length) // hop_length
    starts = np.arange(n_frames) * hop_length
    mean_power = (power[starts + frame_length] - power[starts]) / frame_length
    rms: npt.NDArray[np.float32] = np.sqrt(np.maximum(mean_power, 0.0)).astype(np.float32)
    return rms


def moving_average(x: npt.NDArray[np.floating], window: int) -> npt.NDArray[np.float32]:
    """Centred moving average over ``window`` values, edges repeating the end values.

    Same as ``scipy.ndimage.uniform_filter1d(x, window, mode="nearest")``.
    """
    if window <= 1 or x.size == 0:
        return np.asarray(x, np.float32)
    left = window // 2
    right = window - 1 - left
    padded = np.concatenate((np.full(left, x[0]), x, np.full(right, x[-1]))).astype(np.float64)
    csum = np.concatenate(([0.0], np.cumsum(padded)))
    averaged: npt.NDArray[np.float32] = ((csum[window:] - csum[:-window]) / window).astype(np.float32)
    return averaged


def smoothed_envelope(y: npt.NDArray[np.floating], sr: float, *, frame_length: int = 512,
                      hop_length: int = 128, smoothing_s: float = 0.02
                      ) -> npt.NDArray[np.float32]:
    """RMS envelope smoothed by a ``smoothing_s``-second moving average, one value per hop."""
    return moving_average(rms(y, frame_length=frame_length, hop_length=hop_length),
                          smoothing_window(sr, hop_length, smoothing_s))


def smoothing_window(sr: float, hop_length: int, smoothing_s: float) -> int:
    """The moving average's window of :func:`smoothed_envelope`, envelope values (>= 1)."""
    return max(1, round(smoothing_s * sr / hop_length))

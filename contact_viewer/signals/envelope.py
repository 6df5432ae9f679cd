"""RMS envelope of a signal, the E(t) of the paper's segmentation.

librosa's ``feature.rms`` computes the same values, but importing librosa's feature stack
pulls in scipy.signal and numba (~2.4 s here), more than the viewer's whole start-up budget.
This numpy version is checked against librosa in tests/signals/test_envelope.py.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt


class RmsStream:
    """Frame-wise RMS of a signal handed over in consecutive blocks of any length.

    The values are bit for bit those of :func:`rms` on the whole signal: the running sum
    of squares is carried from block to block (the same float64 additions in the same
    order), and only the last frame's worth of it is kept between blocks. Memory is one
    block, whatever the signal's length.

    Args:
        frame_length: samples a frame.
        hop_length: samples between frame centres; frame i is centred on sample
            ``i * hop_length`` (the signal zero-padded by ``frame_length // 2`` at both ends).
    """

    def __init__(self, *, frame_length: int = 512, hop_length: int = 128) -> None:
        self.frame_length, self.hop_length = frame_length, hop_length
        self._pad = frame_length // 2
        # Running sums of squares P[k] = sum of padded[:k], for k = _base .. _base + len - 1
        # (the leading zero padding sums to 0).
        self._sums = np.zeros(self._pad + 1)
        self._base = 0
        self._next = 0  # the next frame to give
        self.n_samples = 0  # samples pushed

    def push(self, y: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """Add the next samples (shape (k,)); returns the frames they complete, float32."""
        y32 = np.asarray(y, dtype=np.float32).reshape(-1)
        self.n_samples += y32.size
        return self._add(y32.astype(np.float64) ** 2)

    def finish(self) -> npt.NDArray[np.float32]:
        """The last frames (those reaching into the trailing zero padding)."""
        if self.n_samples == 0:
            return np.zeros(0, np.float32)
        return self._add(np.zeros(self._pad))

    def _add(self, squares: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
        if squares.size:
            sums = np.cumsum(np.concatenate((self._sums[-1:], squares)))
            self._sums = np.concatenate((self._sums, sums[1:]))
        end = self._base + self._sums.size - 1  # the last k with P[k] known
        hop, length = self.hop_length, self.frame_length
        n_ready = max(0, (end - length) // hop + 1 - self._next)
        starts = (self._next + np.arange(n_ready)) * hop - self._base
        mean_power = (self._sums[starts + length] - self._sums[starts]) / length
        values: npt.NDArray[np.float32] = np.sqrt(np.maximum(mean_power, 0.0)).astype(
            np.float32)
        self._next += n_ready
        keep_from = self._next * hop - self._base
        if keep_from > 0:
            self._sums = self._sums[keep_from:].copy()
            self._base += keep_from
        return values


def rms(y: npt.NDArray[np.floating], *, frame_length: int = 512, hop_length: int = 128
        ) -> npt.NDArray[np.float32]:
    """Frame-wise RMS, equal to ``librosa.feature.rms(y=y, center=True, pad_mode="constant")[0]``.

    Frame i is centred on sample ``i * hop_length`` (the signal is zero-padded by
    ``frame_length // 2`` at both ends). Returns shape (1 + n // hop_length,), float32.
    Mean power over each frame from a running sum: O(n), no frame copies.
    """
    return rms_blocks([y], frame_length=frame_length, hop_length=hop_length)


def rms_blocks(blocks: Iterable[npt.NDArray[np.floating]], *, frame_length: int = 512,
               hop_length: int = 128) -> npt.NDArray[np.float32]:
    """:func:`rms` of the signal made of ``blocks`` (consecutive pieces, shape (k,)), one
    block held at a time (:class:`RmsStream`)."""
    stream = RmsStream(frame_length=frame_length, hop_length=hop_length)
    parts = [stream.push(block) for block in blocks]
    parts.append(stream.finish())
    return np.concatenate(parts) if len(parts) > 1 else parts[0]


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


def smoothed_envelope_blocks(blocks: Iterable[npt.NDArray[np.floating]], sr: float, *,
                             frame_length: int = 512, hop_length: int = 128,
                             smoothing_s: float = 0.02) -> npt.NDArray[np.float32]:
    """:func:`smoothed_envelope` of the signal made of ``blocks`` (consecutive pieces), the
    samples streamed (one block held); the envelope itself, one value per hop (1/128 of
    the samples), is smoothed whole."""
    return moving_average(rms_blocks(blocks, frame_length=frame_length, hop_length=hop_length),
                          smoothing_window(sr, hop_length, smoothing_s))

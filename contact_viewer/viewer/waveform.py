"""The waveform panels' data: per millisecond, the lowest and the highest sample.

A waveform shown ±2 s around the cursor has a few thousand pixels at most, so every sample
(22,050 a second, each a row of the recording) is more than the panel can draw and the same
audio again beside the playable clip (``/audio/clip``). :func:`minmax_points` keeps, per bin
of :data:`WAVEFORM_BIN_S`, the bin's lowest and highest samples at their own times (samples
of the signal, unchanged); the series is styled with Rerun's ``MinMax`` aggregation, so at
any zoom down to a bin per pixel the panel draws the signal's true extent (the envelope a
plot of every sample shows). :class:`WaveformLogger` does this block by block while the bag
is read, so nothing of the audio is held for it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import rerun as rr

from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.types import mix_to_mono
from contact_viewer.viewer.timelines import timestamps

#: Width of one waveform bin, seconds: its lowest and highest sample are logged.
WAVEFORM_BIN_S = 0.001
#: Samples handed to one ``send_columns`` call at most (bounds the call's temporaries).
_SEND_SAMPLES = 1 << 20


def bin_samples(sample_rate: int) -> int:
    """Samples in one waveform bin at ``sample_rate`` Hz (22 at 22.05 kHz; 1 below 2 kHz)."""
    return max(1, int(sample_rate * WAVEFORM_BIN_S))


def minmax_points(y: npt.NDArray[np.floating], bin_len: int
                  ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.floating]]:
    """Per bin of ``bin_len`` samples of ``y`` (the last may be shorter): its lowest and its
    highest sample, in time order; once when they are the same sample.

    Returns:
        (indices into ``y``, strictly increasing; ``y`` at those indices). With
        ``bin_len <= 2`` that is every sample.
    """
    y = np.asarray(y)
    if bin_len <= 2 or y.size == 0:
        return np.arange(y.size, dtype=np.int64), y
    full = y.size // bin_len * bin_len
    pieces = [y[:full].reshape(-1, bin_len)] if full else []
    if full < y.size:
        pieces.append(y[full:][None, :])
    out: list[npt.NDArray[np.int64]] = []
    offset = 0
    for bins in pieces:
        lo = bins.argmin(axis=1)
        hi = bins.argmax(axis=1)
        base = offset + np.arange(bins.shape[0], dtype=np.int64) * bins.shape[1]
        pairs = np.stack([np.minimum(lo, hi) + base, np.maximum(lo, hi) + base], axis=1)
        keep = np.ones(pairs.shape, bool)
        keep[:, 1] = lo != hi
        out.append(pairs[keep])
        offset += bins.size
    index = np.concatenate(out)
    return index, y[index]


class WaveformLogger:
    """Logs a mono signal on ``entity`` as :func:`minmax_points`, block by block.

    Blocks arrive in order (``add``); samples of a bin split between blocks wait (fewer than
    one bin) for the next; :meth:`close` logs the last, partial bin. Bins start at the first
    sample of each run of contiguous blocks.

    Args:
        rec: the recording.
        entity: the waveform entity (``paths.AUDIO_WAVEFORM`` or ``AUDIO_DENOISED``).
    """

    def __init__(self, rec: rr.RecordingStream, entity: str) -> None:
        self.rec = rec
        self.entity = entity
        self._carry: npt.NDArray[np.float32] = np.empty(0, np.float32)
        self._carry_first = 0  # sample index of self._carry[0]
        self._tb: Timebase | None = None
        self.points = 0  # rows logged

    def add(self, first_index: int, block: npt.NDArray[np.floating], tb: Timebase) -> None:
        """Samples ``first_index ...`` (shape (k,) or (k, channels): the channels' mean is
        logged) at their bag times (``tb.sample_to_ns``)."""
        samples = np.asarray(block, np.float32)
        mono = mix_to_mono(samples) if samples.ndim == 2 else samples
        if self._carry.size and first_index != self._carry_first + self._carry.size:
            self.close()  # a gap: the pending bin ends where its samples end
        if not self._carry.size:
            self._carry_first = first_index
        self._tb = tb
        y = np.concatenate((self._carry, mono)) if self._carry.size else mono
        step = bin_samples(tb.sample_rate)
        full = y.size // step * step
        self._send(self._carry_first, y[:full], step)
        self._carry = y[full:].copy()
        self._carry_first += full

    def close(self) -> None:
        """Log the samples still waiting (the last, partial bin)."""
        if self._carry.size and self._tb is not None:
            self._send(self._carry_first, self._carry, bin_samples(self._tb.sample_rate))
            self._carry_first += self._carry.size
        self._carry = np.empty(0, np.float32)

    def _send(self, first_index: int, y: npt.NDArray[np.float32], step: int) -> None:
        if not y.size or self._tb is None:
            return
        tb = self._tb
        piece = max(step, _SEND_SAMPLES // step * step)
        for start in range(0, y.size, piece):
            index, values = minmax_points(y[start:start + piece], step)
            t_ns = tb.sample_to_ns(index + (first_index + start))
            self.rec.send_columns(self.entity, indexes=timestamps(t_ns, tb.start_ns),
                                  columns=rr.Scalars.columns(
                                      scalars=np.asarray(values, np.float64)))
            self.points += int(index.size)


def log_waveform(rec: rr.RecordingStream, y: npt.NDArray[np.floating], tb: Timebase,
                 entity: str, first_index: int = 0) -> int:
    """Log a whole mono signal (samples ``first_index ...``) as :func:`minmax_points` on
    ``entity``; returns the rows logged."""
    logger = WaveformLogger(rec, entity)
    logger.add(first_index, y, tb)
    logger.close()
    return logger.points

"""Sample-rate conversion (soxr, the resampler librosa itself uses), one function for all."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import numpy.typing as npt


def resample(y: npt.NDArray[np.floating], sr: float, target_sr: float) -> npt.NDArray[np.float32]:
    """Mono ``y`` (shape (n,)) from ``sr`` to ``target_sr`` Hz, soxr high quality.

    A no-op (float32 view) when the rates agree to the hertz.
    """
    y32 = np.ascontiguousarray(y, dtype=np.float32)
    if round(sr) == round(target_sr):
        return y32
    import soxr

    return np.asarray(soxr.resample(y32, float(sr), float(target_sr), quality="HQ"), np.float32)


def resample_blocks(blocks: Iterable[npt.NDArray[np.floating]], sr: float, target_sr: float
                    ) -> Iterator[npt.NDArray[np.float32]]:
    """:func:`resample` of the signal made of ``blocks`` (consecutive mono pieces), streamed
    (soxr's ``ResampleStream``, the same samples as resampling it whole, to the bit): the
    output's consecutive pieces, float32."""
    if round(sr) == round(target_sr):
        for block in blocks:
            yield np.ascontiguousarray(block, dtype=np.float32)
        return
    import soxr

    stream = soxr.ResampleStream(float(sr), float(target_sr), 1, dtype="float32", quality="HQ")
    for block in blocks:
        yield np.asarray(stream.resample_chunk(np.ascontiguousarray(block, np.float32)),
                         np.float32)
    yield np.asarray(stream.resample_chunk(np.zeros(0, np.float32), last=True), np.float32)


class SampleWindows:
    """Cuts windows ``[start, stop)`` (samples) out of a signal given as consecutive blocks,
    holding only the samples from the earliest window still to come on.

    Windows are asked for in order of their starts; :meth:`cut` reads blocks until the
    window is in (or the signal ends) and lets go of what lies before ``keep_from`` (and
    before the last window's length of samples read).
    """

    def __init__(self, blocks: Iterable[npt.NDArray[np.floating]]) -> None:
        self._blocks = iter(blocks)
        self._buffer = np.zeros(0, np.float32)
        self._base = 0  # sample index of _buffer[0]
        self.size: int | None = None  # the signal's length, once it has ended

    def cut(self, start: int, stop: int, *, keep_from: int | None = None
            ) -> tuple[int, npt.NDArray[np.float32]]:
        """(start, samples) of the window ``[start, stop)``: a window ending past the signal
        is moved back to end at its last sample (its length kept where the signal allows),
        as cutting the whole array with ``min(start, n - length), min(stop, n)`` does.
        ``keep_from``: the earliest sample later calls will ask for (default ``start``)."""
        parts = [self._buffer]
        end = self._base + self._buffer.size
        while end < stop and self.size is None:
            block = next(self._blocks, None)
            if block is None:
                self.size = end
                break
            parts.append(np.asarray(block, np.float32))
            end += block.size
        if len(parts) > 1:
            self._buffer = np.concatenate(parts)
        if self.size is not None:
            start, stop = min(start, self.size - (stop - start)), min(stop, self.size)
        if start < self._base:
            raise ValueError(f"sample {start} was let go (windows asked out of order)")
        out = self._buffer[start - self._base:max(start, stop) - self._base].copy()
        # Kept too: the last window's length of samples read, for a window moved back to
        # end at the signal's last sample.
        drop = min(keep_from if keep_from is not None else start, end - (stop - start)
                   ) - self._base
        if drop > 0:
            self._buffer = self._buffer[drop:].copy()
            self._base += drop
        return start, out

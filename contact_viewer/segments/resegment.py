"""One signal segmented with many parameter sets: its envelope computed once, not per change.

``segment_audio`` spends nearly all its time on the RMS envelope, a pass over every sample
(0.4 s and ~1 GB of float64 temporaries for 30 minutes at 22.05 kHz), while a change of a
threshold's parameter (``alpha_offset``, ``beta_factor``, ``delta_min_s``,
``gamma_squeeze_s``, ``min_contrast``, ``noise_k``, the two percentiles) needs none of it, and
a change of ``smoothing_s`` needs only the moving average over the frames. A
:class:`Resegmenter` keeps the frame-wise RMS of each (``frame_length``, ``hop_length``) and,
for the last few smoothing windows, the smoothed envelope E, its times, its percentiles and
its noise floors:
:meth:`Resegmenter.segment` gives what ``segment_audio`` gives on the same signal (the same
functions on the same arrays: equal to the last bit).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import (
    EnvelopeStats,
    FloatArray,
    SegmentationResult,
    segment_envelope,
)
from contact_viewer.signals.envelope import moving_average, rms_blocks, smoothing_window

#: Smoothed envelopes kept (each ~12 bytes a hop: 3.7 MB for 30 minutes at hop 128).
KEEP_ENVELOPES = 4
#: Samples a block of the RMS pass (``signals.envelope.rms_blocks``: the same values as one
#: pass over the whole signal, with one block's float64 squares held, 8 MB, not the signal's).
RMS_BLOCK = 1 << 20
#: Segmentations kept for parameter sets seen before (undo, stepping back and forth); those
#: of one smoothing share its envelope's arrays.
KEEP_RESULTS = 64


@dataclass(frozen=True)
class Envelope:
    """One smoothed envelope of the signal and what the thresholds need of it.

    Attributes:
        values: E, one value a hop (``segment.envelope``), signal units.
        times_s: each value's time, seconds from the first sample.
        stats: its percentiles and noise floors, each computed once.
    """

    values: npt.NDArray[np.float32]
    times_s: npt.NDArray[np.float64]
    stats: EnvelopeStats


class Resegmenter:
    """``segment_audio(y, sr, params=..., label=...)`` for many parameter sets of one signal.

    Args:
        y: mono samples, shape (n,) (kept by reference: not copied, not changed); or a
            function giving the signal anew as consecutive blocks (a bag's compact audio
            read block by block: the float32 signal is then never held whole).
        sr: sample rate, Hz.
        n_samples: the signal's length, samples (needed when ``y`` gives blocks).
        keep: smoothed envelopes kept (least recently used dropped first).
        keep_results: segmentations kept, by parameters and label (the same).

    Attributes:
        rms_passes: passes over the signal so far (one per frame and hop used).
        smoothings: smoothed envelopes computed so far.
    """

    def __init__(self, y: FloatArray | Callable[[], Iterable[FloatArray]], sr: float, *,
                 n_samples: int | None = None, keep: int = KEEP_ENVELOPES,
                 keep_results: int = KEEP_RESULTS) -> None:
        if callable(y):
            if n_samples is None:
                raise ValueError("n_samples is needed with a signal given in blocks")
            self._blocks = y
            self.n_samples = int(n_samples)
        else:
            signal = y
            self._blocks = lambda: (signal[i:i + RMS_BLOCK]
                                    for i in range(0, signal.size, RMS_BLOCK))
            self.n_samples = int(signal.size)
        self.sr = float(sr)
        self.keep = max(1, keep)
        self.keep_results = max(1, keep_results)
        self._results: OrderedDict[tuple[object, ...], SegmentationResult] = OrderedDict()
        self.rms_passes = 0
        self.smoothings = 0
        self._rms: dict[tuple[int, int], npt.NDArray[np.float32]] = {}
        self._envelopes: OrderedDict[tuple[int, int, int], Envelope] = OrderedDict()

    def keep_result(self, result: SegmentationResult, *, label: str = "unknown") -> None:
        """Keep ``result``, ``segment_audio(y, sr, params=result.params, label=label)``
        computed already (a bag's analysis), and its envelope for the frame, hop and
        smoothing of its parameters."""
        params = result.params
        key = self._key(params)
        if key not in self._envelopes:
            self._store(key, result.envelope.astype(np.float32, copy=False), params)
        self._remember((*params.to_dict().values(), label), result)

    def envelope(self, params: SegmentationParams) -> Envelope:
        """The smoothed envelope of ``params`` (frame, hop, smoothing), computed once."""
        key = self._key(params)
        found = self._envelopes.get(key)
        if found is not None:
            self._envelopes.move_to_end(key)
            return found
        frames = self._rms.get(key[:2])
        if frames is None:
            frames = rms_blocks(self._blocks(), frame_length=params.frame_length,
                                hop_length=params.hop_length)
            self._rms[key[:2]] = frames
            self.rms_passes += 1
        self.smoothings += 1
        return self._store(key, moving_average(frames, key[2]), params)

    def _key(self, params: SegmentationParams) -> tuple[int, int, int]:
        """(frame_length, hop_length, smoothing window in values): what E depends on."""
        return (params.frame_length, params.hop_length,
                smoothing_window(self.sr, params.hop_length, params.smoothing_s))

    def _store(self, key: tuple[int, int, int], values: npt.NDArray[np.float32],
               params: SegmentationParams) -> Envelope:
        hop_s = params.hop_length / self.sr
        found = Envelope(values, np.arange(values.size, dtype=np.float64) * hop_s,
                         EnvelopeStats(values))
        self._envelopes[key] = found
        while len(self._envelopes) > self.keep:
            self._envelopes.popitem(last=False)
        return found

    def segment(self, params: SegmentationParams, *, label: str = "unknown"
                ) -> SegmentationResult:
        """What ``segment_audio(y, sr, params=params, label=label)`` returns (the same
        object for parameters and label seen before)."""
        key = (*params.to_dict().values(), label)
        found = self._results.get(key)
        if found is not None:
            self._results.move_to_end(key)
            return found
        env = self.envelope(params)
        return self._remember(key, segment_envelope(
            env.values, self.sr, self.n_samples, params=params, label=label,
            times_s=env.times_s, stats=env.stats))

    def _remember(self, key: tuple[object, ...], result: SegmentationResult
                  ) -> SegmentationResult:
        self._results[key] = result
        self._results.move_to_end(key)
        while len(self._results) > self.keep_results:
            self._results.popitem(last=False)
        return result

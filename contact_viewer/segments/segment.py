"""The paper's contact segmentation as one pure function on a mono signal.

Equations (Data Annotation section of the paper)::

    T_contact     = F_noise + (F_signal - F_noise) * alpha_offset
    T_non-contact = beta_factor * T_contact
    C(t)          = 1 if E(t) > T_contact else 0

E(t) is the RMS envelope (``frame_length`` / ``hop_length`` samples) smoothed by a moving
average of ``smoothing_s``; F_noise and F_signal are its ``noise_percentile`` and
``signal_percentile``. Contact intervals are runs of C = 1, merged across gaps of at most
``gamma_squeeze_s`` and then kept if at least ``delta_min_s`` long (merging first keeps a
prod with brief silences in one piece, as the paper's text asks). Non-contact intervals are
runs where E stays below T_non-contact for at least ``delta_min_s``. What lies between the
two thresholds belongs to neither (a dead band).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.intervals import merge_gaps, runs, subtract_intervals
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.signals.envelope import smoothed_envelope

FloatArray = npt.NDArray[np.floating]


@dataclass(frozen=True)
class Segment:
    """One labelled interval.

    Attributes:
        start_s: start, seconds (from the audio's first sample unless shifted).
        end_s: end, seconds, > start_s.
        contact: True for contact, False for non-contact (ambient).
        label: class name (leaf, twig, trunk, ambient, or unknown).
        source: ``auto`` (from segmentation) or ``manual`` (a user's edit).
    """

    start_s: float
    end_s: float
    contact: bool
    label: str
    source: str = "auto"

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def shifted(self, offset_s: float) -> Segment:
        """The same interval with both ends moved by ``offset_s`` seconds."""
        return Segment(self.start_s + offset_s, self.end_s + offset_s, self.contact, self.label,
                       self.source)

    def to_dict(self) -> dict[str, object]:
        return {"start_s": round(self.start_s, 6), "end_s": round(self.end_s, 6),
                "contact": self.contact, "label": self.label, "source": self.source}


@dataclass(frozen=True)
class SegmentationResult:
    """Envelope, thresholds and intervals of one signal.

    Attributes:
        params: the parameters used.
        sample_rate: Hz of the input signal.
        envelope: smoothed RMS envelope E, one value per hop (same units as the signal).
        envelope_times_s: time of each envelope value, seconds from the first sample.
        f_noise, f_signal: the envelope percentiles.
        t_contact, t_non_contact: the two thresholds.
        contrast_ok: False when F_signal < min_contrast * F_noise (no contact reported).
        segments: sorted, non-overlapping intervals, seconds from the first sample.
        warnings: human-readable notes (low contrast, too short a signal).
    """

    params: SegmentationParams
    sample_rate: float
    envelope: FloatArray
    envelope_times_s: FloatArray
    f_noise: float
    f_signal: float
    t_contact: float
    t_non_contact: float
    contrast_ok: bool
    segments: tuple[Segment, ...]
    warnings: tuple[str, ...] = field(default=())

    @property
    def contrast(self) -> float:
        """F_signal / F_noise (inf when the noise floor is exactly zero)."""
        return self.f_signal / self.f_noise if self.f_noise > 0 else float("inf")


def envelope(y: FloatArray, sr: float, *, params: SegmentationParams) -> FloatArray:
    """Smoothed RMS envelope E of ``y``, one value every ``params.hop_length`` samples.

    Frame i is centred on sample ``i * hop_length``.
    """
    return smoothed_envelope(y, sr, frame_length=params.frame_length,
                             hop_length=params.hop_length, smoothing_s=params.smoothing_s)


def segment_audio(
    y: FloatArray,
    sr: float,
    *,
    params: SegmentationParams | None = None,
    label: str = "unknown",
) -> SegmentationResult:
    """Segment a mono signal into contact and non-contact intervals.

    Args:
        y: mono samples, shape (n,), any float scale.
        sr: sample rate, Hz.
        params: segmentation parameters (default: the ``paper`` preset).
        label: the bag's class. Contact intervals take it; non-contact ones are ``ambient``.
            A bag labelled ``ambient`` has no contact: its whole span is one non-contact
            interval.

    Returns:
        A SegmentationResult with times in seconds from the first sample.
    """
    params = params or SegmentationParams()
    hop_s = params.hop_length / sr
    duration_s = y.size / sr
    env = envelope(y, sr, params=params)
    times = np.arange(env.size, dtype=np.float64) * hop_s
    if env.size == 0:
        return SegmentationResult(params, sr, env, times, 0.0, 0.0, 0.0, 0.0, False, (),
                                  ("no audio samples to segment",))

    f_noise = float(np.percentile(env, params.noise_percentile))
    f_signal = float(np.percentile(env, params.signal_percentile))
    t_contact = f_noise + (f_signal - f_noise) * params.alpha_offset
    t_non_contact = params.beta_factor * t_contact
    contrast_ok = f_signal >= params.min_contrast * f_noise and f_signal > 0
    warnings: list[str] = []

    def to_seconds(index_runs: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        # Frame i covers [i - 1/2, i + 1/2) hops around its centre; clip to the signal.
        bounds = (index_runs.astype(np.float64) - 0.5) * hop_s
        return np.clip(bounds, 0.0, duration_s)

    segments: list[Segment] = []
    if label == AMBIENT:
        segments.append(Segment(0.0, duration_s, False, AMBIENT))
    else:
        if contrast_ok:
            contact = merge_gaps(to_seconds(runs(env > t_contact)), params.gamma_squeeze_s)
            segments += [Segment(float(s), float(e), True, label) for s, e in contact
                         if e - s >= params.delta_min_s]
        else:
            ratio = f_signal / f_noise if f_noise > 0 else float("inf")
            warnings.append(
                f"envelope contrast F_signal/F_noise = {ratio:.2f} is below "
                f"min_contrast = {params.min_contrast:g}: no contact interval reported"
            )
        # A quiet stretch inside a merged contact (gamma_squeeze_s >= delta_min_s) belongs
        # to that contact, not to a non-contact interval overlapping it.
        contact_spans = [(s.start_s, s.end_s) for s in segments]
        quiet = subtract_intervals(map(tuple, to_seconds(runs(env < t_non_contact))),
                                   contact_spans)
        segments += [Segment(float(s), float(e), False, AMBIENT) for s, e in quiet
                     if e - s >= params.delta_min_s]
        segments.sort(key=lambda seg: seg.start_s)

    return SegmentationResult(
        params=params,
        sample_rate=sr,
        envelope=env,
        envelope_times_s=times,
        f_noise=f_noise,
        f_signal=f_signal,
        t_contact=t_contact,
        t_non_contact=t_non_contact,
        contrast_ok=contrast_ok,
        segments=tuple(segments),
        warnings=tuple(warnings),
    )

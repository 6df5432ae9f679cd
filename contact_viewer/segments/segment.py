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

The thresholds are relative, so the equations alone find "contact" in noise alone. The noise
guard separates the two from the envelope's own distribution, in dB (:func:`noise_floor`):
on the level L = 20 log10 E (E floored at 1e-9 of its largest value), the noise part starts
as the levels at or below L's ``2 * noise_percentile``-th percentile (at least the 1st, at
most the 100th), then becomes every level below its median + :data:`NOISE_CLIP_SIGMAS` (3)
robust standard deviations, again and again until it stops changing. Its median
level (dB) and robust standard deviation (1.4826 times the median absolute deviation of L,
in dB, at least :data:`MIN_NOISE_STD_DB` = 0.1 dB) give ``T_noise``, the level
``noise_k`` standard deviations above that median: ``10 ** ((median_db + noise_k * std_db)
/ 20)``, in E's units. E counts as contact only above both T_contact and T_noise
(T_contact is raised to T_noise when the paper's value lies inside the noise), and a
contact interval is kept only if E is above that threshold for at least ``delta_min_s`` in
total inside it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import reduce
from operator import add

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.intervals import runs, subtract_intervals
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
        t_contact, t_non_contact: the two thresholds applied (``t_contact`` is
            ``max(t_contact_paper, t_noise)``, ``t_non_contact = beta_factor * t_contact``).
        contrast_ok: False when no contact interval could be reported: nothing stands out
            of the noise floor (or F_signal < min_contrast * F_noise).
        noise_median: median of the envelope's noise part (same units as E).
        noise_std_db: robust standard deviation of its level 20 log10 E, dB.
        t_noise: the noise guard's level, ``noise_k * noise_std_db`` dB above
            ``noise_median`` (same units as E).
        t_contact_paper: the paper's T_contact, F_noise + (F_signal - F_noise) * alpha.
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
    noise_median: float = 0.0
    noise_std_db: float = 0.0
    t_noise: float = 0.0
    t_contact_paper: float = 0.0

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


#: The noise part of E: levels below its median + NOISE_CLIP_SIGMAS robust standard deviations.
NOISE_CLIP_SIGMAS = 3.0
#: The noise floor's robust standard deviation is taken as at least this, dB.
MIN_NOISE_STD_DB = 0.1
#: Envelope values are floored at this fraction of the largest before taking levels in dB.
_LEVEL_FLOOR = 1e-9


def level_db(env: FloatArray) -> npt.NDArray[np.float64]:
    """20 log10 of an envelope, floored at 1e-9 of its largest value (dB, re 1 signal unit)."""
    e = np.asarray(env, dtype=np.float64)
    top = float(e.max()) if e.size else 0.0
    floor = top * _LEVEL_FLOOR if top > 0 else 1e-30
    return np.asarray(20.0 * np.log10(np.maximum(e, floor)), dtype=np.float64)


def noise_floor(env: FloatArray, *, start_percentile: float = 20.0) -> tuple[float, float]:
    """Median level and robust standard deviation of the noise part of an envelope, in dB.

    Works on the level L = 20 log10 E (a steady noise's envelope is near-symmetric there,
    and gated residual noise with rare bursts is not mistaken for a wide floor). Starts
    from the levels at or below the ``start_percentile``-th percentile (noise in any
    recording where at least that share is without contact), then repeats: median, robust
    standard deviation (1.4826 times the median absolute deviation, at least
    :data:`MIN_NOISE_STD_DB`), and the noise part becomes every level below median +
    :data:`NOISE_CLIP_SIGMAS` standard deviations, until it stops changing.

    Args:
        env: envelope values, shape (n,), n >= 1, same units as the signal.
        start_percentile: percentile of ``env`` bounding the first guess, in (0, 100].

    Returns:
        (median_db, std_db): dB re 1 signal unit, and dB.
    """
    return noise_floor_sorted(np.sort(level_db(env)), start_percentile=start_percentile)


def noise_floor_sorted(levels: npt.NDArray[np.float64], *, start_percentile: float = 20.0
                       ) -> tuple[float, float]:
    """:func:`noise_floor` from an envelope's levels already taken and sorted
    (``np.sort(level_db(env))``, dB): the same values, without the sort."""
    part = levels[levels <= np.percentile(levels, start_percentile)]
    median = std = 0.0
    for _ in range(200):
        median = float(np.median(part))
        std = max(1.4826 * float(np.median(np.abs(part - median))), MIN_NOISE_STD_DB)
        count = max(1, int(np.searchsorted(levels, median + NOISE_CLIP_SIGMAS * std)))
        if count == part.size:
            break
        part = levels[:count]
    return median, std


class EnvelopeStats:
    """The percentiles and noise floors of one envelope E, each computed once: what the
    thresholds need of E (``np.percentile(env, q)``, :func:`noise_floor`), so that a
    segmentation of the same E with other thresholds does not compute them again.

    Args:
        env: the envelope (not copied; must not change).
    """

    def __init__(self, env: FloatArray) -> None:
        self.env = env
        self._sorted_levels: npt.NDArray[np.float64] | None = None
        self._percentiles: dict[float, float] = {}
        self._floors: dict[float, tuple[float, float]] = {}

    def percentile(self, q: float) -> float:
        """``np.percentile(env, q)``, signal units."""
        found = self._percentiles.get(q)
        if found is None:
            found = self._percentiles[q] = float(np.percentile(self.env, q))
        return found

    def noise_floor(self, start_percentile: float) -> tuple[float, float]:
        """``noise_floor(env, start_percentile=start_percentile)``: (median dB, std dB)."""
        found = self._floors.get(start_percentile)
        if found is None:
            if self._sorted_levels is None:
                self._sorted_levels = np.sort(level_db(self.env))
            found = noise_floor_sorted(self._sorted_levels, start_percentile=start_percentile)
            self._floors[start_percentile] = found
        return found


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
    return segment_envelope(envelope(y, sr, params=params), sr, y.size, params=params,
                            label=label)


def segment_envelope(
    env: FloatArray,
    sr: float,
    n_samples: int,
    *,
    params: SegmentationParams,
    label: str = "unknown",
    times_s: FloatArray | None = None,
    stats: EnvelopeStats | None = None,
) -> SegmentationResult:
    """:func:`segment_audio` from the signal's envelope: the thresholds and intervals only.

    Args:
        env: ``envelope(y, sr, params=params)`` (E, one value a hop).
        sr: the signal's sample rate, Hz.
        n_samples: the signal's length, samples.
        params: the parameters ``env`` was computed with (frame, hop, smoothing) and the
            thresholds' parameters.
        label: as for :func:`segment_audio`.
        times_s: ``env``'s times (``np.arange(env.size) * hop_length / sr``, seconds),
            when the caller keeps them; made here otherwise.
        stats: ``EnvelopeStats(env)``, when the caller keeps it for other thresholds.

    Returns:
        What :func:`segment_audio` returns for the same signal and parameters.
    """
    hop_s = params.hop_length / sr
    duration_s = n_samples / sr
    times = times_s if times_s is not None else np.arange(env.size, dtype=np.float64) * hop_s
    if env.size == 0:
        return SegmentationResult(params, sr, env, times, 0.0, 0.0, 0.0, 0.0, False, (),
                                  ("no audio samples to segment",))

    stats = stats if stats is not None else EnvelopeStats(env)
    f_noise = stats.percentile(params.noise_percentile)
    f_signal = stats.percentile(params.signal_percentile)
    t_contact_paper = f_noise + (f_signal - f_noise) * params.alpha_offset
    noise_db, noise_std_db = stats.noise_floor(min(100.0, max(2 * params.noise_percentile, 1.0)))
    noise_median = 10.0 ** (noise_db / 20.0)
    t_noise = 10.0 ** ((noise_db + params.noise_k * noise_std_db) / 20.0)
    t_contact = max(t_contact_paper, t_noise)
    t_non_contact = params.beta_factor * t_contact
    contrast = f_signal / f_noise if f_noise > 0 else float("inf")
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
            for s, e, above_s in _contact_candidates(env > t_contact, to_seconds, hop_s,
                                                     params.gamma_squeeze_s):
                # The noise guard: above the threshold for delta_min_s in total (one frame
                # at least), not only spanning it.
                if e - s >= params.delta_min_s and above_s >= max(params.delta_min_s, hop_s):
                    segments.append(Segment(s, e, True, label))
            contrast_ok = bool(segments)
            if not contrast_ok:
                warnings.append(
                    f"no contact interval: the envelope never stands out of its noise floor "
                    f"(median {noise_median:.4g}, robust std {noise_std_db:.2f} dB) by "
                    f"noise_k = {params.noise_k:g} robust standard deviations "
                    f"(T_noise = {t_noise:.4g}) for delta_min_s = {params.delta_min_s:g} s "
                    f"(envelope contrast F_signal/F_noise = {contrast:.2f})")
        else:
            warnings.append(
                f"envelope contrast F_signal/F_noise = {contrast:.2f} is below "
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
        if t_non_contact < f_noise:
            warnings.append(_below_floor_warning(params, t_contact, t_non_contact, f_noise,
                                                 noise_db, noise_std_db))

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
        noise_median=noise_median,
        noise_std_db=noise_std_db,
        t_noise=t_noise,
        t_contact_paper=t_contact_paper,
    )


def _contact_candidates(above: npt.NDArray[np.bool_],
                        to_seconds: Callable[[npt.NDArray[np.int64]], npt.NDArray[np.float64]],
                        hop_s: float, gamma_s: float) -> list[tuple[float, float, float]]:
    """Runs of ``above`` merged across gaps of at most ``gamma_s`` seconds.

    Returns (start_s, end_s, seconds above the threshold inside) per merged run. The runs
    are disjoint and sorted, so their ends never decrease: a run joins the merged run before
    it when its start is at most ``gamma_s`` after the previous run's end, and the merged
    run ends where its last run does. Its seconds above are summed run by run, in order
    (the same float additions as a merge done one run at a time).
    """
    index_runs = runs(above)
    if not len(index_runs):
        return []
    bounds = to_seconds(index_runs)
    starts, ends = bounds[:, 0], bounds[:, 1]
    first = np.ones(len(bounds), dtype=bool)
    first[1:] = ~(starts[1:] - ends[:-1] <= gamma_s)
    heads = np.flatnonzero(first)
    tails = np.append(heads[1:], len(bounds))
    lengths = (index_runs[:, 1] - index_runs[:, 0]).astype(np.float64) * hop_s
    each = lengths.tolist()
    above_s = [each[h] if t - h == 1 else reduce(add, each[h:t])
               for h, t in zip(heads.tolist(), tails.tolist(), strict=True)]
    return list(zip(starts[heads].tolist(), ends[tails - 1].tolist(), above_s, strict=True))


def _below_floor_warning(params: SegmentationParams, t_contact: float, t_non_contact: float,
                         f_noise: float, noise_db: float, noise_std_db: float) -> str:
    """The warning for a T_non-contact below the noise floor, naming the two fixes."""
    # A beta_factor putting T_non-contact two robust std above the noise floor's median.
    wanted = 10.0 ** ((noise_db + 2 * noise_std_db) / 20.0) / t_contact if t_contact > 0 else 1.0
    step = float(np.ceil(wanted * 20 - 1e-9) / 20)
    beta = (f"a larger beta_factor (about {step:.2f})" if step <= 1 else
            "a larger beta_factor (none <= 1 is enough here)")
    return (f"T_non-contact = {t_non_contact:.4g} (beta_factor {params.beta_factor:g} x "
            f"T_contact {t_contact:.4g}) is below the noise floor F_noise = {f_noise:.4g}: "
            f"little or no non-contact (ambient) interval can be found; denoise against a "
            f"noise reference (--noise-ref WAV, or [denoise] in the config) or use {beta}")

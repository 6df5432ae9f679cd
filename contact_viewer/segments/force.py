"""Contact from the force-torque sensor: a second opinion on the audio segmentation.

The paper says force verified the annotation; the authors' scripts never read it. Here
contact is wherever the bias-free force magnitude stays above a threshold::

    F'(t)     = F(t) - median_t F            (per axis: removes the sensor's bias)
    m(t)      = |F'(t)|                      (Euclidean norm over the axes, N)
    threshold = median(m) + k * 1.4826 * MAD(m), at least floor_n   (when not given)
    contact   = runs of m > threshold, merged across gaps <= gap_s, kept if >= min_duration_s

The median is the no-contact baseline as long as the probe touches nothing for more than
half of the recording; 1.4826 * MAD is the standard deviation of Gaussian noise, estimated
without being pulled up by the contacts themselves. ``floor_n`` keeps a perfectly quiet or
quantised sensor (MAD = 0) from calling every tick a contact.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ParameterError, check_parameters
from contact_viewer.segments.intervals import (
    Interval,
    merge_gaps,
    runs,
    subtract_intervals,
    union_intervals,
)
from contact_viewer.segments.segment import Segment

#: Scale from the median absolute deviation to the standard deviation of Gaussian noise.
MAD_TO_SIGMA = 1.4826


def force_threshold(magnitude_n: npt.NDArray[np.floating], *, k: float = 5.0,
                    floor_n: float = 0.2) -> float:
    """The automatic contact threshold on a bias-free force magnitude, N.

    ``median(m) + k * 1.4826 * MAD(m)``, at least ``floor_n``. NaNs are ignored.
    """
    m = magnitude_n[np.isfinite(magnitude_n)]
    if m.size == 0:
        return float(floor_n)
    med = float(np.median(m))
    mad = float(np.median(np.abs(m - med)))
    return max(med + k * MAD_TO_SIGMA * mad, float(floor_n))


#: Rows of force centred and squared at a time.
_BLOCK_ROWS = 1 << 16


def force_magnitude(force_n: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Bias-free force magnitude, N, shape (n,).

    ``force_n`` is (n,) for one axis or a magnitude, or (n, d) for d axes (usually x, y,
    z). The median of each axis is subtracted first (the sensor's bias, which drifts
    between recordings), then the Euclidean norm is taken; for one axis that is ``|F -
    median F|``.
    """
    f = np.asarray(force_n, dtype=np.float64)
    if f.ndim == 1:
        f = f[:, None]
    if f.ndim != 2:
        raise ParameterError(f"force_n must have shape (n,) or (n, axes), found {f.shape}")
    if f.shape[0] == 0:
        return np.zeros(0, dtype=np.float64)
    # Per axis, over finite samples only (a dropped sample must not shift the baseline).
    bias = np.array([np.median(col[np.isfinite(col)]) if np.isfinite(col).any() else 0.0
                     for col in f.T])
    magnitude = np.empty(f.shape[0], np.float64)
    # In blocks: an hour at 250 Hz is 21.6 MB a temporary of (n, 3); each row as at once.
    for lo in range(0, f.shape[0], _BLOCK_ROWS):
        centred = f[lo:lo + _BLOCK_ROWS] - bias  # squared in place
        np.multiply(centred, centred, out=centred)
        np.sqrt(np.sum(centred, axis=1), out=magnitude[lo:lo + _BLOCK_ROWS])
    return magnitude


def force_contact(
    t_s: npt.ArrayLike,
    force_n: npt.ArrayLike,
    *,
    threshold_n: float | None = None,
    min_duration_s: float = 0.1,
    gap_s: float = 0.1,
    k: float = 5.0,
    floor_n: float = 0.2,
    magnitude_n: npt.NDArray[np.float64] | None = None,
) -> tuple[Interval, ...]:
    """Contact intervals from a force signal.

    Args:
        t_s: sample times, seconds, shape (n,), non-decreasing (any origin; the intervals
            use the same one).
        force_n: force, newtons, shape (n,) or (n, axes) (see ``force_magnitude``).
        threshold_n: contact when the bias-free magnitude exceeds this, N; None chooses it
            from the data (``force_threshold`` with ``k`` and ``floor_n``).
        min_duration_s: shortest contact kept, seconds (after merging).
        gap_s: contact runs separated by at most this are merged, seconds.
        k: MADs above the median for the automatic threshold.
        floor_n: lowest automatic threshold, N.
        magnitude_n: ``force_magnitude(force_n)`` when the caller has it already (it is
            not computed again), or None.

    Returns:
        Sorted, non-overlapping ``(start_s, end_s)`` pairs. A run's edges lie halfway
        between the last sample below and the first above the threshold (clipped to the
        first and last sample times). Non-finite samples count as no contact.

    Raises:
        ParameterError: shapes differ, times are not finite and non-decreasing, or a
            parameter is negative.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1:
        raise ParameterError(f"t_s must have shape (n,), found {t.shape}")
    magnitude = force_magnitude(force_n) if magnitude_n is None else magnitude_n
    if magnitude.shape[0] != t.shape[0]:
        raise ParameterError(
            f"t_s has {t.shape[0]} samples but force_n has {magnitude.shape[0]}"
        )
    check_parameters([
        ("min_duration_s", min_duration_s, min_duration_s >= 0, ">= 0 seconds"),
        ("gap_s", gap_s, gap_s >= 0, ">= 0 seconds"),
        ("k", k, k >= 0, ">= 0 (robust standard deviations)"),
        ("floor_n", floor_n, floor_n >= 0, ">= 0 N"),
        ("threshold_n", threshold_n, threshold_n is None or bool(np.isfinite(threshold_n)),
         "a finite force in N (or None)"),
    ])
    if t.size == 0:
        return ()
    if not np.isfinite(t).all() or np.any(np.diff(t) < 0):
        raise ParameterError("t_s must be finite and non-decreasing (sort the samples first)")

    threshold = force_threshold(magnitude, k=k, floor_n=floor_n) if threshold_n is None \
        else float(threshold_n)
    above = np.isfinite(magnitude) & (magnitude > threshold)
    index_runs = runs(above)
    if len(index_runs) == 0:
        return ()
    # Sample i stands for the time from halfway after sample i-1 to halfway before i+1.
    edges = np.concatenate(([t[0]], (t[:-1] + t[1:]) / 2, [t[-1]]))
    bounds = np.column_stack((edges[index_runs[:, 0]], edges[index_runs[:, 1]]))
    merged = merge_gaps(bounds, gap_s)
    return tuple((float(s), float(e)) for s, e in merged if e - s >= min_duration_s)


def _clip(intervals: Iterable[Interval], span: Interval) -> list[Interval]:
    lo, hi = span
    return union_intervals((max(s, lo), min(e, hi)) for s, e in intervals)


DisagreementKind = Literal["audio_only", "force_only"]


@dataclass(frozen=True)
class Disagreement:
    """Where audio and force disagree about contact.

    Attributes:
        seconds: total time, seconds, where exactly one of them says contact.
        intervals: ``(start_s, end_s, kind)`` sorted by start; kind ``audio_only`` (audio
            contact, no force) or ``force_only`` (force contact, audio silent or
            non-contact).
        span_s: length of the compared span, seconds.
    """

    seconds: float
    intervals: tuple[tuple[float, float, DisagreementKind], ...]
    span_s: float

    @property
    def fraction(self) -> float:
        """``seconds`` as a fraction of the span (0 when the span is empty)."""
        return self.seconds / self.span_s if self.span_s > 0 else 0.0


def disagreement(
    audio_segments: Sequence[Segment],
    force_intervals: Iterable[Interval],
    *,
    span: Interval,
    min_duration_s: float = 0.0,
) -> Disagreement:
    """Compare audio contact with force contact over ``span`` (seconds, same time base).

    Only audio *contact* intervals count: non-contact intervals and the dead band between
    the thresholds are both "no contact" here, since force has no dead band.

    Args:
        audio_segments: intervals from the segmentation or a label file.
        force_intervals: ``force_contact`` output.
        span: ``(start_s, end_s)`` compared, usually where both streams have data.
        min_duration_s: disagreements shorter than this, seconds, are ignored (in both
            ``seconds`` and ``intervals``): edge jitter between two sensors is not a
            disagreement worth reviewing.
    """
    lo, hi = float(span[0]), float(span[1])
    check_parameters([("span", span, hi >= lo, "(start_s, end_s) with end >= start")])
    audio = _clip(((s.start_s, s.end_s) for s in audio_segments if s.contact), (lo, hi))
    force = _clip(force_intervals, (lo, hi))
    pieces: list[tuple[float, float, DisagreementKind]] = [
        (s, e, "audio_only") for s, e in subtract_intervals(audio, force)
    ]
    pieces += [(s, e, "force_only") for s, e in subtract_intervals(force, audio)]
    pieces = sorted((p for p in pieces if p[1] - p[0] >= min_duration_s), key=lambda p: p[0])
    return Disagreement(
        seconds=float(sum(e - s for s, e, _ in pieces)),
        intervals=tuple(pieces),
        span_s=hi - lo,
    )

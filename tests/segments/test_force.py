"""Force-based contact and its comparison with the audio segmentation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contact_viewer.errors import ParameterError
from contact_viewer.segments.force import (
    disagreement,
    force_contact,
    force_magnitude,
    force_threshold,
)
from contact_viewer.segments.intervals import subtract_intervals, union_intervals
from contact_viewer.segments.segment import Segment

RATE_HZ = 250.0


def _force(duration_s: float, pushes: list[tuple[float, float, float]], *, bias=(0.0, 0.0, 0.0),
           noise_n: float = 0.05, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A 3-axis force signal at 250 Hz: sensor bias plus noise, plus ``(start, end, newtons)``
    pushes along z."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * RATE_HZ)) / RATE_HZ
    f = np.asarray(bias, dtype=np.float64) + noise_n * rng.standard_normal((t.size, 3))
    for start, end, newtons in pushes:
        f[(t >= start) & (t < end), 2] += newtons
    return t, f


def test_finds_pushes_despite_sensor_bias() -> None:
    t, f = _force(10.0, [(2.0, 3.0, 2.0), (6.0, 8.5, -1.5)], bias=(4.0, -7.0, 12.0))
    intervals = force_contact(t, f)
    assert len(intervals) == 2
    for (start, end), (want_start, want_end) in zip(intervals, [(2.0, 3.0), (6.0, 8.5)],
                                                     strict=True):
        assert abs(start - want_start) <= 2 / RATE_HZ
        assert abs(end - want_end) <= 2 / RATE_HZ


def test_time_origin_is_kept() -> None:
    t, f = _force(5.0, [(1.0, 2.0, 3.0)])
    shifted = force_contact(t + 1_700_000_000.0, f)
    assert abs(shifted[0][0] - 1_700_000_001.0) < 0.01


def test_gaps_are_merged_and_short_pushes_dropped() -> None:
    t, f = _force(10.0, [(1.0, 2.0, 2.0), (2.05, 3.0, 2.0), (5.0, 5.04, 5.0)])
    assert len(force_contact(t, f, gap_s=0.1, min_duration_s=0.1)) == 1
    assert len(force_contact(t, f, gap_s=0.0, min_duration_s=0.01)) == 3


def test_explicit_threshold() -> None:
    t, f = _force(6.0, [(1.0, 2.0, 0.8), (3.0, 4.0, 3.0)])
    assert len(force_contact(t, f, threshold_n=0.5)) == 2
    assert len(force_contact(t, f, threshold_n=2.0)) == 1


def test_contact_at_the_end_is_kept() -> None:
    t, f = _force(4.0, [(3.0, 4.0, 2.0)])
    (_start, end), = force_contact(t, f)
    assert end == pytest.approx(t[-1])


def test_quiet_sensor_gives_no_contact() -> None:
    t, f = _force(10.0, [])
    assert force_contact(t, f) == ()
    assert force_contact(t, np.zeros_like(f)) == ()  # MAD = 0: the floor applies


def test_one_axis_and_nan_samples() -> None:
    t, f = _force(6.0, [(2.0, 3.0, 2.0)])
    z = f[:, 2].copy()
    z[100:110] = np.nan
    assert len(force_contact(t, z)) == 1


def test_magnitude_removes_bias() -> None:
    m = force_magnitude(np.array([[1.0, 2.0], [1.0, 2.0], [4.0, 6.0]]))
    assert m.tolist() == [0.0, 0.0, 5.0]


def test_threshold_rule() -> None:
    m = np.array([1.0, 1.0, 2.0, 2.0, 3.0])
    # median 2, MAD 1
    assert force_threshold(m, k=2.0, floor_n=0.0) == pytest.approx(2.0 + 2.0 * 1.4826)
    assert force_threshold(m, k=0.0, floor_n=10.0) == 10.0


def test_empty_input() -> None:
    assert force_contact(np.zeros(0), np.zeros((0, 3))) == ()


@pytest.mark.parametrize(
    ("t", "f", "kwargs", "needle"),
    [
        (np.arange(5.0), np.zeros(4), {}, "samples"),
        (np.array([0.0, 2.0, 1.0]), np.zeros(3), {}, "non-decreasing"),
        (np.arange(3.0), np.zeros((3, 3, 1)), {}, "shape"),
        (np.arange(3.0), np.zeros(3), {"gap_s": -1.0}, "gap_s"),
        (np.arange(3.0), np.zeros(3), {"threshold_n": float("nan")}, "threshold_n"),
    ],
)
def test_bad_input(t: np.ndarray, f: np.ndarray, kwargs: dict[str, float], needle: str) -> None:
    with pytest.raises(ParameterError, match=needle):
        force_contact(t, f, **kwargs)


def test_disagreement_counts_only_contact() -> None:
    audio = (
        Segment(0.0, 2.0, False, "ambient"),
        Segment(2.0, 5.0, True, "leaf"),
        Segment(7.0, 8.0, True, "leaf"),
    )
    force = ((2.5, 5.5), (9.0, 9.5))
    d = disagreement(audio, force, span=(0.0, 10.0))
    assert d.intervals == (
        (2.0, 2.5, "audio_only"),
        (5.0, 5.5, "force_only"),
        (7.0, 8.0, "audio_only"),
        (9.0, 9.5, "force_only"),
    )
    assert d.seconds == pytest.approx(2.5)
    assert d.fraction == pytest.approx(0.25)


def test_disagreement_is_clipped_to_the_span_and_ignores_jitter() -> None:
    audio = (Segment(0.0, 5.0, True, "leaf"),)
    force = ((0.02, 6.0),)
    d = disagreement(audio, force, span=(1.0, 5.5))
    assert d.intervals == ((5.0, 5.5, "force_only"),)
    d = disagreement(audio, force, span=(0.0, 10.0), min_duration_s=0.05)
    assert d.intervals == ((5.0, 6.0, "force_only"),)
    assert d.seconds == pytest.approx(1.0)
    with pytest.raises(ParameterError, match="span"):
        disagreement(audio, force, span=(2.0, 1.0))


def test_agreeing_streams() -> None:
    t, f = _force(10.0, [(2.0, 4.0, 2.0)])
    force = force_contact(t, f)
    audio = tuple(Segment(s, e, True, "leaf") for s, e in force)
    d = disagreement(audio, force, span=(0.0, 10.0))
    assert d.seconds == 0.0 and d.intervals == ()


_pairs = st.lists(st.tuples(st.integers(0, 100), st.integers(1, 20)), max_size=8).map(
    lambda xs: [(float(s), float(s + w)) for s, w in xs])


def _covered(intervals: list[tuple[float, float]], x: float) -> bool:
    return any(s <= x < e for s, e in intervals)


@settings(max_examples=200, deadline=None)
@given(a=_pairs, b=_pairs)
def test_interval_algebra(a: list[tuple[float, float]], b: list[tuple[float, float]]) -> None:
    union = union_intervals(a)
    diff = subtract_intervals(a, b)
    for seq in (union, diff):
        assert all(s < e for s, e in seq)
        assert all(e1 < s2 for (_, e1), (s2, _) in itertools.pairwise(seq))
    for x in np.arange(0.25, 125.0, 0.5):
        assert _covered(union, x) == _covered(a, x)
        assert _covered(diff, x) == (_covered(a, x) and not _covered(b, x))


def test_the_magnitude_squared_in_place_and_given_once_are_the_old_values() -> None:
    # the oracle: the magnitude as it was computed (a squared copy), and force_contact
    # computing it itself; NaNs and a bias on every axis
    t, f = _force(30.0, [(5.0, 6.0, 3.0), (12.0, 12.5, 2.0), (20.0, 24.0, 4.0)],
                  bias=(0.7, -1.2, 9.8), seed=5)
    f[100:103, 1] = np.nan
    bias = np.array([np.median(c[np.isfinite(c)]) for c in f.T])
    old = np.sqrt(np.sum((f - bias) ** 2, axis=1))
    magnitude = force_magnitude(f)
    np.testing.assert_array_equal(magnitude, old)
    threshold = force_threshold(magnitude)
    alone = force_contact(t, f, threshold_n=threshold)
    assert len(alone) == 3
    assert force_contact(t, f, threshold_n=threshold, magnitude_n=magnitude) == alone

"""Properties of ``segment_audio`` on random piecewise signals (hypothesis).

Each property test counts the branches its examples went through and fails when an
interesting one never ran (a property that held only because no example reached it).
"""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.params import PRESETS, SegmentationParams
from contact_viewer.segments.segment import SegmentationResult, segment_audio

SR = 4000.0  # low rate keeps each example fast; the algorithm only sees envelope frames


@st.composite
def piecewise_signals(draw: st.DrawFn) -> np.ndarray:
    """Concatenated pieces of Gaussian noise, each with its own length and loudness (from
    near silence to loud contact), the shape of a contact-mic recording."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    pieces = draw(st.lists(
        st.tuples(st.floats(0.02, 2.0), st.sampled_from([0.0, 1e-4, 1e-3, 0.01, 0.1, 0.5, 1.0])),
        min_size=1, max_size=10,
    ))
    return np.concatenate([amp * rng.standard_normal(max(1, int(d * SR))) for d, amp in pieces])


params_strategy = st.builds(
    SegmentationParams,
    frame_length=st.just(256),
    hop_length=st.sampled_from([64, 128]),
    smoothing_s=st.sampled_from([0.0, 0.02, 0.05]),
    alpha_offset=st.floats(0.0, 1.0),
    beta_factor=st.floats(0.01, 1.0),
    delta_min_s=st.floats(0.0, 1.5),
    gamma_squeeze_s=st.floats(0.0, 1.0),
    min_contrast=st.sampled_from([1.0, 1.0, 3.0]),
    noise_k=st.sampled_from([0.0, 2.0, 5.0, 5.0, 8.0]),
)

SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _check_common(result: SegmentationResult, duration_s: float) -> None:
    p = result.params
    segs = result.segments
    contact = [s for s in segs if s.contact]
    quiet = [s for s in segs if not s.contact]
    assert [s.start_s for s in segs] == sorted(s.start_s for s in segs)
    for s in segs:
        assert 0.0 <= s.start_s < s.end_s <= duration_s + 1e-9
        assert s.source == "auto"
        assert (s.label == AMBIENT) != s.contact
    for group in (contact, quiet):
        for a, b in itertools.pairwise(group):
            assert a.end_s <= b.start_s
    for s in contact:
        assert s.duration_s >= p.delta_min_s - 1e-9
    for a, b in itertools.pairwise(contact):
        assert b.start_s - a.end_s > p.gamma_squeeze_s
    for s in quiet:
        assert s.duration_s >= p.delta_min_s - 1e-9
        inside = (result.envelope_times_s >= s.start_s) & (result.envelope_times_s <= s.end_s)
        assert inside.any()
        assert np.all(result.envelope[inside] < result.t_non_contact)
    # The threshold applied is the paper's, raised to the noise guard's level when lower.
    assert result.t_contact == max(result.t_contact_paper, result.t_noise)
    assert result.t_non_contact == pytest.approx(p.beta_factor * result.t_contact)
    assert result.t_noise >= result.noise_median
    hop_s = p.hop_length / SR
    for s in contact:
        # A contact interval starts and ends on frames above T_contact (merging only fills
        # the gaps between such frames) ...
        frames = np.flatnonzero(
            (result.envelope_times_s >= s.start_s) & (result.envelope_times_s <= s.end_s))
        assert result.envelope[frames[0]] > result.t_contact
        assert result.envelope[frames[-1]] > result.t_contact
        # ... and is above it for delta_min_s in total (the noise guard), one frame at least.
        above_s = np.count_nonzero(result.envelope[frames] > result.t_contact) * hop_s
        assert above_s >= max(p.delta_min_s, hop_s) - 1e-9
    if not result.contrast_ok:
        assert not contact


def test_segment_audio_properties() -> None:
    seen: Counter[str] = Counter()

    @SETTINGS
    @given(y=piecewise_signals(), params=params_strategy)
    def check(y: np.ndarray, params: SegmentationParams) -> None:
        result = segment_audio(y, SR, params=params, label="twig")
        _check_common(result, y.size / SR)
        assert result.envelope.shape == result.envelope_times_s.shape
        branches = {
            "contact": any(s.contact for s in result.segments),
            "non_contact": any(not s.contact for s in result.segments),
            "no_contact_reported": not result.contrast_ok,
            "threshold_raised_to_noise_guard": result.t_noise > result.t_contact_paper,
            "min_contrast_refused": any("min_contrast" in w for w in result.warnings),
        }
        for name, hit in branches.items():
            if hit:
                event(name)
                seen[name] += 1

    check()
    for name in ("contact", "non_contact", "no_contact_reported",
                 "threshold_raised_to_noise_guard", "min_contrast_refused"):
        assert seen[name] >= 5, (name, seen)


def test_contact_and_non_contact_never_overlap() -> None:
    seen: Counter[str] = Counter()

    @SETTINGS
    @given(y=piecewise_signals(), params=params_strategy)
    def check(y: np.ndarray, params: SegmentationParams) -> None:
        segs = segment_audio(y, SR, params=params, label="leaf").segments
        for a, b in itertools.pairwise(segs):
            assert a.end_s <= b.start_s
        kinds = {s.contact for s in segs}
        if kinds == {True, False}:
            event("both kinds")
            seen["both"] += 1

    check()
    assert seen["both"] >= 10, seen


def test_steady_noise_alone_is_never_contact() -> None:
    """One piece of stationary noise, any level, any preset-like parameters: no contact."""
    seen: Counter[str] = Counter()

    @settings(max_examples=200, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(seed=st.integers(0, 2**32 - 1), amp=st.sampled_from([1e-4, 0.01, 1.0]),
           duration_s=st.floats(3.0, 30.0), alpha=st.floats(0.0, 1.0),
           delta_min_s=st.floats(0.05, 1.5), gamma=st.floats(0.0, 1.0),
           smoothing_s=st.sampled_from([0.0, 0.02, 0.05]))
    def check(seed: int, amp: float, duration_s: float, alpha: float, delta_min_s: float,
              gamma: float, smoothing_s: float) -> None:
        y = amp * np.random.default_rng(seed).standard_normal(int(duration_s * SR))
        params = SegmentationParams(frame_length=256, hop_length=64, smoothing_s=smoothing_s,
                                    alpha_offset=alpha, delta_min_s=delta_min_s,
                                    gamma_squeeze_s=gamma)
        result = segment_audio(y, SR, params=params, label="leaf")
        assert not any(s.contact for s in result.segments), result.segments
        # Without the guard the paper's threshold lies inside the noise (the case it is for).
        if result.t_contact_paper < result.t_noise:
            event("paper threshold inside the noise")
            seen["inside"] += 1

    check()
    assert seen["inside"] >= 100, seen


def test_a_planted_piece_above_steady_noise_is_found_at_its_place() -> None:
    """Noise, a louder piece of 1-3 s (8-40 dB above), noise: exactly that one contact."""
    seen: Counter[str] = Counter()

    @settings(max_examples=150, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow])
    @given(seed=st.integers(0, 2**32 - 1), snr_db=st.floats(8.0, 40.0),
           before_s=st.floats(1.5, 5.0), length_s=st.floats(1.0, 3.0),
           after_s=st.floats(1.5, 5.0), alpha=st.floats(0.0, 0.3),
           delta_min_s=st.floats(0.0, 0.9), gamma=st.floats(0.0, 0.5),
           preset=st.sampled_from(["paper", "tree_classifier"]))
    def check(seed: int, snr_db: float, before_s: float, length_s: float, after_s: float,
              alpha: float, delta_min_s: float, gamma: float, preset: str) -> None:
        rng = np.random.default_rng(seed)
        n0, n1, n2 = (int(t * SR) for t in (before_s, length_s, after_s))
        y = 0.01 * rng.standard_normal(n0 + n1 + n2)
        y[n0:n0 + n1] += 0.01 * 10 ** (snr_db / 20) * rng.standard_normal(n1)
        params = PRESETS[preset].replace(frame_length=256, hop_length=64, alpha_offset=alpha,
                                         delta_min_s=delta_min_s, gamma_squeeze_s=gamma)
        result = segment_audio(y, SR, params=params, label="trunk")
        found = [(s.start_s, s.end_s) for s in result.segments if s.contact]
        assert len(found) == 1, (found, result.warnings)
        # Within one RMS frame plus the smoothing window of the planted edges.
        tol = params.frame_length / SR + params.smoothing_s
        assert abs(found[0][0] - n0 / SR) <= tol and abs(found[0][1] - (n0 + n1) / SR) <= tol
        if snr_db < 10.0:
            event("contact under 10 dB")
            seen["quiet"] += 1

    check()
    assert seen["quiet"] >= 5, seen


def test_tree_classifier_preset_overlap_regression() -> None:
    rng = np.random.default_rng(0)

    def piece(d: float, a: float) -> np.ndarray:
        return a * rng.standard_normal(int(d * SR))

    y = np.concatenate([piece(2, 0.01), piece(1, 1), piece(0.2, 0.001), piece(1, 1),
                        piece(2, 0.01)])
    segs = segment_audio(y, SR, params=PRESETS["tree_classifier"], label="leaf").segments
    assert any(s.contact for s in segs)
    for a, b in itertools.pairwise(segs):
        assert a.end_s <= b.start_s


@settings(max_examples=30, deadline=None)
@given(y=piecewise_signals())
def test_ambient_bag_is_one_non_contact_interval(y: np.ndarray) -> None:
    segs = segment_audio(y, SR, label=AMBIENT).segments
    assert len(segs) == 1
    assert segs[0].contact is False and segs[0].start_s == 0.0
    assert segs[0].end_s == pytest.approx(y.size / SR)


def test_contact_at_the_end_is_not_dropped() -> None:
    rng = np.random.default_rng(1)
    y = np.concatenate([0.01 * rng.standard_normal(int(3 * SR)), rng.standard_normal(int(2 * SR))])
    result = segment_audio(y, SR, params=PRESETS["paper"], label="leaf")
    last = result.segments[-1]
    assert last.contact and last.end_s == pytest.approx(y.size / SR)
    assert last.start_s == pytest.approx(3.0, abs=0.1)

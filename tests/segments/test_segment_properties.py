"""Properties of ``segment_audio`` on random piecewise signals (hypothesis)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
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
    min_contrast=st.sampled_from([1.0, 3.0]),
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
    for s in contact:
        # A contact interval starts and ends on frames above T_contact (merging only fills
        # the gaps between such frames).
        frames = np.flatnonzero(
            (result.envelope_times_s >= s.start_s) & (result.envelope_times_s <= s.end_s))
        assert result.envelope[frames[0]] > result.t_contact
        assert result.envelope[frames[-1]] > result.t_contact
    if not result.contrast_ok:
        assert not contact


@SETTINGS
@given(y=piecewise_signals(), params=params_strategy)
def test_segment_audio_properties(y: np.ndarray, params: SegmentationParams) -> None:
    result = segment_audio(y, SR, params=params, label="twig")
    _check_common(result, y.size / SR)
    assert result.envelope.shape == result.envelope_times_s.shape


@SETTINGS
@given(y=piecewise_signals(), params=params_strategy)
def test_contact_and_non_contact_never_overlap(y: np.ndarray,
                                               params: SegmentationParams) -> None:
    segs = segment_audio(y, SR, params=params, label="leaf").segments
    for a, b in itertools.pairwise(segs):
        assert a.end_s <= b.start_s


def test_tree_classifier_preset_overlap_regression() -> None:
    rng = np.random.default_rng(0)

    def piece(d: float, a: float) -> np.ndarray:
        return a * rng.standard_normal(int(d * SR))

    y = np.concatenate([piece(2, 0.01), piece(1, 1), piece(0.2, 0.001), piece(1, 1),
                        piece(2, 0.01)])
    segs = segment_audio(y, SR, params=PRESETS["tree_classifier"], label="leaf").segments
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

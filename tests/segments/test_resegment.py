"""The cached re-segmentation (``segments.resegment``) against the full path, ``segment_audio``
on the signal, as the oracle; and that a threshold's change does not touch the signal."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt
import pytest
from segmentation_oracle import assert_same_result, count_rms_passes

from contact_viewer.segments import resegment
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.resegment import Resegmenter
from contact_viewer.segments.segment import segment_audio

SR = 22_050.0


def _signal(seed: int = 0, duration_s: float = 40.0) -> npt.NDArray[np.float32]:
    """Noise with bursts of contact (louder, 0.4-3 s) and brief clicks between them."""
    rng = np.random.default_rng(seed)
    y = rng.standard_normal(int(duration_s * SR)).astype(np.float32) * 0.01
    t = 1.0
    while t < duration_s - 4:
        length = float(rng.uniform(0.4, 3.0))
        y[int(t * SR):int((t + length) * SR)] *= float(rng.uniform(4.0, 30.0))
        click = t + length + float(rng.uniform(0.3, 1.0))
        y[int(click * SR):int((click + 0.02) * SR)] *= 15.0
        t += length + float(rng.uniform(1.0, 3.0))
    return y


#: Parameter sets stepped through as a user would: thresholds, then smoothing back and
#: forth (0.021 s rounds to another window than 0.02 s; 0.0205 s to the same one), presets'
#: values, a hop of its own.
STEPS: list[dict[str, float | int]] = [
    {}, {"alpha_offset": 0.3}, {"beta_factor": 0.2}, {"delta_min_s": 0.2},
    {"gamma_squeeze_s": 0.0}, {"noise_k": 0.5}, {"noise_percentile": 3.0},
    {"signal_percentile": 97.0}, {"min_contrast": 4.0}, {"smoothing_s": 0.05},
    {"alpha_offset": 0.05}, {"smoothing_s": 0.021}, {"smoothing_s": 0.0205},
    {"smoothing_s": 0.0}, {"smoothing_s": 0.02}, {"beta_factor": 1.0},
    {"hop_length": 256}, {"alpha_offset": 0.9},
]


def _walk() -> Iterator[SegmentationParams]:
    params = SegmentationParams()
    for change in STEPS:
        params = params.replace(**change)
        yield params


@pytest.mark.parametrize(("label", "block"), [("leaf", 65_537), ("ambient", 1 << 20)])
def test_cached_segmentation_equals_segment_audio(label: str, block: int,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Also with the RMS pass over many blocks of an odd length (40 s: 14 of 65537)."""
    monkeypatch.setattr(resegment, "RMS_BLOCK", block)
    y = _signal()
    segmenter = Resegmenter(y, SR)
    for params in [*_walk(), *_walk()]:  # the second walk from the caches
        assert_same_result(segmenter.segment(params, label=label),
                    segment_audio(y, SR, params=params, label=label))


def test_a_signal_without_contact_gives_the_same_warnings() -> None:
    y = np.random.default_rng(3).standard_normal(int(10 * SR)).astype(np.float32)
    segmenter = Resegmenter(y, SR)
    for params in _walk():
        want = segment_audio(y, SR, params=params, label="leaf")
        assert_same_result(segmenter.segment(params, label="leaf"), want)
    assert want.warnings  # the oracle saw no contact


@pytest.fixture
def rms_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    return count_rms_passes(monkeypatch)


def test_threshold_changes_do_not_recompute_the_envelope(rms_calls: list[int]) -> None:
    y = _signal(seed=1, duration_s=20.0)
    segmenter = Resegmenter(y, SR)
    params = SegmentationParams()
    segmenter.keep_result(segment_audio(y, SR, params=params, label="leaf"), label="leaf")
    assert rms_calls == [y.size]  # the analysis's own pass
    for change in ({"alpha_offset": 0.3}, {"beta_factor": 0.2}, {"delta_min_s": 0.1},
                   {"gamma_squeeze_s": 0.6}, {"noise_k": 2.0}, {"noise_percentile": 5.0},
                   {"signal_percentile": 95.0}, {"min_contrast": 2.0}):
        params = params.replace(**change)
        segmenter.segment(params, label="leaf")
    assert rms_calls == [y.size]
    assert (segmenter.rms_passes, segmenter.smoothings) == (0, 0)
    # A new smoothing: one pass for the frames' RMS, then the moving average only.
    for smoothing in (0.05, 0.08, 0.05, 0.02):
        segmenter.segment(params.replace(smoothing_s=smoothing), label="leaf")
    assert rms_calls == [y.size, y.size]
    assert (segmenter.rms_passes, segmenter.smoothings) == (1, 2)


def test_the_caches_are_bounded() -> None:
    y = _signal(seed=2, duration_s=5.0)
    segmenter = Resegmenter(y, SR, keep=2, keep_results=3)
    first = segmenter.segment(SegmentationParams(), label="leaf")
    assert segmenter.segment(SegmentationParams(), label="leaf") is first
    for alpha in (0.2, 0.3, 0.4):
        segmenter.segment(SegmentationParams(alpha_offset=alpha), label="leaf")
    again = segmenter.segment(SegmentationParams(), label="leaf")
    assert again is not first  # dropped, made again: equal
    assert_same_result(again, first)
    for smoothing in (0.03, 0.04, 0.05):
        segmenter.segment(SegmentationParams(smoothing_s=smoothing), label="leaf")
    assert segmenter.smoothings == 4 and len(segmenter._envelopes) == 2  # 0.02 s first


def _merged_one_run_at_a_time(above: npt.NDArray[np.bool_], hop_s: float, duration_s: float,
                              gamma_s: float) -> list[tuple[float, float, float]]:
    """The contact candidates as the segmentation merged them before it was vectorised:
    one run at a time (the oracle of ``segment._contact_candidates``)."""
    from contact_viewer.segments.intervals import runs

    index_runs = runs(above)
    bounds = np.clip((index_runs.astype(np.float64) - 0.5) * hop_s, 0.0, duration_s)
    out: list[tuple[float, float, float]] = []
    for (s, e), (i0, i1) in zip(bounds, index_runs, strict=True):
        length = float(i1 - i0) * hop_s
        if out and s - out[-1][1] <= gamma_s:
            out[-1] = (out[-1][0], max(out[-1][1], float(e)), out[-1][2] + length)
        else:
            out.append((float(s), float(e), length))
    return out


@pytest.mark.parametrize("gamma_s", [0.0, 0.0058, 0.05, 0.3, 2.0])
def test_contact_candidates_equal_the_merge_one_run_at_a_time(gamma_s: float) -> None:
    from contact_viewer.segments.segment import _contact_candidates

    rng = np.random.default_rng(7)
    hop_s = 128 / SR
    duration_s = 20_000 * hop_s - 0.001

    def to_seconds(index_runs: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        return np.clip((index_runs.astype(np.float64) - 0.5) * hop_s, 0.0, duration_s)

    for p in (0.02, 0.3, 0.5, 0.9):
        above = rng.random(20_000) < p
        above[0] = above[-1] = True  # runs at both ends, clipped there
        want = _merged_one_run_at_a_time(above, hop_s, duration_s, gamma_s)
        assert _contact_candidates(above, to_seconds, hop_s, gamma_s) == want
    assert _contact_candidates(np.zeros(5, bool), to_seconds, hop_s, gamma_s) == []


def test_a_signal_given_in_blocks_segments_the_same() -> None:
    """Blocks of odd lengths, read anew for each RMS pass (a bag's compact audio)."""
    y = _signal(seed=4, duration_s=12.0)
    edges = [0, 1, 70_001, 70_002, 200_000, y.size]
    reads: list[int] = []

    def blocks() -> Iterator[npt.NDArray[np.float32]]:
        reads.append(1)
        return (y[a:b] for a, b in itertools.pairwise(edges))

    segmenter = Resegmenter(blocks, SR, n_samples=y.size)
    for params in _walk():
        assert_same_result(segmenter.segment(params, label="leaf"),
                           segment_audio(y, SR, params=params, label="leaf"))
    assert len(reads) == segmenter.rms_passes == 2  # hop 128, then hop 256
    with pytest.raises(ValueError, match="n_samples"):
        Resegmenter(blocks, SR)

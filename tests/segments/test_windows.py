"""Window planning: grid, skipped tail, majority and inside labelling rules."""

from __future__ import annotations

import time

import pytest

from contact_viewer.errors import ParameterError
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import plan_windows

SEGS = [
    Segment(0.0, 2.0, False, "ambient"),
    Segment(2.0, 4.0, True, "twig"),
    # 4.0-4.5: dead band, labelled by nothing
    Segment(4.5, 6.0, False, "ambient"),
]


def test_grid_centres_and_tail_skipped() -> None:
    wins = plan_windows(6.1, [], window_s=0.8, stride_s=0.4)
    # Starts 0, 0.4, ..., 5.2 (5.2 + 0.8 = 6.0 <= 6.1); 5.6 + 0.8 > 6.1 is skipped, not padded.
    assert [w.index for w in wins] == list(range(14))
    assert wins[-1].start_s == pytest.approx(5.2)
    assert all(w.end_s <= 6.1 for w in wins)
    assert all(w.center_s == pytest.approx((w.start_s + w.end_s) / 2) for w in wins)
    assert all(w.truth is None and w.segment is None for w in wins)


def test_exact_fit_and_too_short() -> None:
    assert len(plan_windows(1.2, [], window_s=0.8, stride_s=0.4)) == 2  # 0-0.8, 0.4-1.2
    assert plan_windows(0.79, [], window_s=0.8) == []
    assert plan_windows(0.0, []) == []


def test_majority_rule() -> None:
    wins = {round(w.start_s, 3): w for w in plan_windows(6.0, SEGS)}
    assert wins[0.0].truth == "ambient" and wins[0.0].segment == 0
    assert wins[1.2].truth == "ambient"   # 1.2-2.0: all ambient
    assert wins[1.6].truth is None        # 1.6-2.4: half ambient, half twig: no majority
    assert wins[2.0].truth == "twig" and wins[2.0].segment == 1
    assert wins[3.6].truth == "twig"      # 3.6-4.4: twig 0.4 s (half), then the dead band
    assert wins[4.0].truth is None        # 4.0-4.8: ambient only 0.3 s of 0.8
    assert wins[4.4].truth == "ambient"   # 4.4-5.2: ambient 0.7 s


def test_majority_half_is_enough() -> None:
    # A window exactly half inside an interval takes its label when nothing covers more.
    segs = [Segment(0.0, 0.4, True, "leaf")]
    (w,) = plan_windows(0.8, segs, window_s=0.8, stride_s=0.4)
    assert w.truth == "leaf"


def test_inside_rule_only_whole_windows() -> None:
    wins = plan_windows(6.0, SEGS, rule="inside")
    assert wins, "expected windows"
    for w in wins:
        seg = SEGS[w.segment]  # type: ignore[index]
        assert seg.start_s - 1e-9 <= w.start_s and w.end_s <= seg.end_s + 1e-9
        assert w.truth == seg.label
    # Indices keep their grid position, so they are comparable with the majority rule.
    assert {round(w.start_s, 3) for w in wins} >= {0.0, 1.2, 2.0, 3.2, 4.8, 5.2}
    assert 1.6 not in {round(w.start_s, 3) for w in wins}


def test_unknown_labels_label_nothing() -> None:
    segs = [Segment(0.0, 2.0, True, "unknown")]
    assert all(w.truth is None for w in plan_windows(2.0, segs))
    assert plan_windows(2.0, segs, rule="inside") == []
    assert plan_windows(2.0, segs, classes=None)[0].truth == "unknown"


@pytest.mark.parametrize("kwargs", [{"window_s": 0}, {"stride_s": -1}, {"rule": "centre"}])
def test_bad_parameters(kwargs: dict[str, object]) -> None:
    with pytest.raises(ParameterError):
        plan_windows(5.0, [], **kwargs)  # type: ignore[arg-type]


def test_fast_for_a_long_bag() -> None:
    segs = [Segment(float(i), i + 0.7, i % 2 == 0, "leaf" if i % 2 == 0 else "ambient")
            for i in range(600)]
    t = time.perf_counter()
    wins = plan_windows(600.0, segs)
    assert len(wins) == 1499
    assert time.perf_counter() - t < 0.5

"""Window planning: grid, skipped tail, majority and inside labelling rules (per class)."""

from __future__ import annotations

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


def test_inside_rule_labels_only_whole_windows() -> None:
    wins = plan_windows(6.0, SEGS, rule="inside")
    # Every grid window is still there (it is predicted); only whole ones have a truth.
    assert [w.index for w in wins] == [w.index for w in plan_windows(6.0, SEGS)]
    labelled = [w for w in wins if w.truth is not None]
    for w in labelled:
        seg = SEGS[w.segment]  # type: ignore[index]
        assert seg.start_s - 1e-9 <= w.start_s and w.end_s <= seg.end_s + 1e-9
        assert w.truth == seg.label
    assert {round(w.start_s, 3) for w in labelled} == {0.0, 0.4, 0.8, 1.2, 2.0, 2.4, 2.8, 3.2,
                                                       4.8, 5.2}
    assert all(w.segment is None for w in wins if w.truth is None)


def test_majority_is_counted_per_class_over_fragments() -> None:
    # 0.7 s of ambient in a 0.8 s window, in two fragments (an interval split by an edit):
    # 0.35 s each, neither half of the window on its own, together a clear majority.
    segs = [Segment(0.0, 0.35, False, "ambient"), Segment(0.35, 0.7, False, "ambient", "manual"),
            Segment(0.7, 0.8, True, "leaf")]
    (w,) = plan_windows(0.8, segs, window_s=0.8, stride_s=0.4)
    assert w.truth == "ambient"
    assert w.segment in (0, 1)
    # Inside: the two fragments cover 0.7 s, the leaf the rest: not one class throughout.
    assert plan_windows(0.8, segs, rule="inside")[0].truth is None
    # Without the leaf the fragments cover the whole window: inside holds.
    whole = [Segment(0.0, 0.3, False, "ambient"), Segment(0.3, 0.8, False, "ambient")]
    (w,) = plan_windows(0.8, whole, rule="inside")
    assert w.truth == "ambient" and w.segment == 1  # the fragment overlapping it most


def test_contact_fragments_outvote_a_longer_single_interval() -> None:
    # twig 0.3 + 0.2 s (two fragments) against one ambient interval of 0.3 s: twig wins,
    # although the largest single interval is ambient.
    segs = [Segment(0.0, 0.3, True, "twig"), Segment(0.3, 0.5, True, "twig"),
            Segment(0.5, 0.8, False, "ambient")]
    (w,) = plan_windows(0.8, segs)
    assert w.truth == "twig" and w.segment == 0


def test_overlapping_intervals_of_one_class_count_once() -> None:
    # Two leaf entries over the same 0.3 s do not make 0.6 s of leaf.
    segs = [Segment(0.0, 0.3, True, "leaf"), Segment(0.0, 0.3, True, "leaf", "manual")]
    (w,) = plan_windows(0.8, segs)
    assert w.truth is None


def test_unknown_labels_label_nothing() -> None:
    segs = [Segment(0.0, 2.0, True, "unknown")]
    assert all(w.truth is None for w in plan_windows(2.0, segs))
    assert all(w.truth is None for w in plan_windows(2.0, segs, rule="inside"))
    assert plan_windows(2.0, segs, classes=None)[0].truth == "unknown"


@pytest.mark.parametrize("kwargs", [{"window_s": 0}, {"stride_s": -1}, {"rule": "centre"}])
def test_bad_parameters(kwargs: dict[str, object]) -> None:
    with pytest.raises(ParameterError):
        plan_windows(5.0, [], **kwargs)  # type: ignore[arg-type]


def test_a_long_bag() -> None:
    # 600 s: leaf 0.7 s into every even second, ambient into every odd one, 0.3 s gaps.
    segs = [Segment(float(i), i + 0.7, i % 2 == 0, "leaf" if i % 2 == 0 else "ambient")
            for i in range(600)]
    wins = plan_windows(600.0, segs)
    assert len(wins) == 1499
    # A window starting on a whole second holds 0.7 s of that second's class.
    for w in wins[::5]:
        if abs(w.start_s - round(w.start_s)) < 1e-9:
            assert w.truth == ("leaf" if round(w.start_s) % 2 == 0 else "ambient")

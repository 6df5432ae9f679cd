"""What makes a value in a label file valid (contact_viewer.labels.values): each check names
the first problem, or gives None."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone

import pytest

from contact_viewer.labels.values import (
    format_time,
    is_int,
    is_number,
    label_problem,
    segments_problem,
    time_problem,
)
from contact_viewer.segments.segment import Segment


@pytest.mark.parametrize("label", ["leaf", "bark", "Zweig (dünn)", "trunk 2"])
def test_any_class_every_format_can_carry_is_a_label(label: str) -> None:
    assert label_problem(label) is None


@pytest.mark.parametrize("label", ["", " leaf", "leaf ", "le\taf", "leaf\n", "x\x7f", 3, None])
def test_labels_no_format_can_carry_are_refused(label: object) -> None:
    assert label_problem(label) is not None


def test_bools_are_no_numbers() -> None:
    assert is_int(3) and not is_int(True) and not is_int(3.0)
    assert is_number(3) and is_number(0.5) and not is_number(False) and not is_number("1")


def test_times_are_utc_with_milliseconds() -> None:
    moment = datetime(2025, 5, 1, 12, 2, 3, 120456, tzinfo=timezone(timedelta(hours=2)))
    assert format_time(moment) == "2025-05-01T10:02:03.120Z"
    assert time_problem(format_time(datetime.now(UTC)), "t") is None
    assert time_problem("2025-05-01T10:02:03+00:00", "t") is None
    assert "UTC" in (time_problem("2025-05-01T12:02:03+02:00", "created_at") or "")
    assert "created_at" in (time_problem("2025-05-01T12:02:03", "created_at") or "")
    assert "ISO-8601" in (time_problem("yesterday", "t") or "")


def test_sorted_touching_intervals_are_valid() -> None:
    segs = (Segment(0.0, 1.5, False, "ambient"), Segment(1.5, 4.0, True, "leaf", "manual"))
    assert segments_problem(segs) is None


@pytest.mark.parametrize(
    ("segments", "needle"),
    [
        ((Segment(1.0, 1.0, True, "leaf"),), "must be greater than"),
        ((Segment(0.0, float("inf"), True, "leaf"),), "finite"),
        ((Segment(2.0, 3.0, True, "leaf"), Segment(0.0, 1.0, True, "leaf")), "not sorted"),
        ((Segment(0.0, 2.0, True, "leaf"), Segment(1.0, 3.0, True, "leaf")),
         "segments[1]: [1.0, 3.0] s overlaps the previous interval [0.0, 2.0] s"),
        ((Segment(0.0, 1.0, True, "leaf", "robot"),), "source='robot'"),
        ((Segment(0.0, 1.0, True, ""),), "label must be a non-empty string"),
    ],
)
def test_interval_lists_name_the_bad_interval(segments: tuple[Segment, ...],
                                               needle: str) -> None:
    problem = segments_problem(segments)
    assert problem is not None and needle in problem

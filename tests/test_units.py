"""contact_viewer.units: the one way an interval's seconds are written for people."""

from __future__ import annotations

from contact_viewer.units import span_text


def test_a_span_reads_start_dash_end_in_seconds() -> None:
    assert span_text(3.21, 4.0) == "3.21-4.00 s"
    assert span_text(1.0, 2.5, digits=3, unit="") == "1.000-2.500"


def test_a_span_starting_before_the_bag_does_not_read_as_a_minus() -> None:
    # "-0.19-0.61" reads as two negative numbers; a start before the bag's first message
    # (audio buffered before it) is written with "to".
    assert span_text(-0.186, 0.61) == "-0.19 to 0.61 s"

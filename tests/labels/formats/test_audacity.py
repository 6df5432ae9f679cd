"""Audacity label tracks (``labels.formats.audacity``): the layout written, tracks as
Audacity writes them (spectral lines, point labels, CRLF, decimal commas), errors naming
the line."""

from __future__ import annotations

import pytest
from label_samples import AUDACITY_TRACK, SEGS

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.formats import export_labels, import_labels


def test_audacity_layout() -> None:
    assert export_labels(SEGS[:2], "audacity") == (
        "0.000000\t1.500000\tambient\n1.500000\t4.250000\tleaf\n")


def test_audacity_spectral_lines_and_blank_lines_are_skipped() -> None:
    text = "1.0\t2.0\tleaf\n\\\t100.0\t2000.0\n\n3.0\t4.5\tleaf\n"
    assert len(import_labels(text, "audacity", bag_label="leaf")) == 2


def test_audacity_input_is_sorted() -> None:
    back = import_labels("3\t4\tleaf\n1\t2\tleaf\n", "audacity", bag_label="leaf")
    assert [s.start_s for s in back] == [1.0, 3.0]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("1.0\t2.0\tleaf\nabc\t3\tleaf\n", "line 2: start time 'abc'"),
        ("1.0\n", "line 1: expected start<TAB>end"),
        ("2.0\t2.0\tleaf\n", r"only point labels \(start == end, line 1\)"),
        ("3.0\t2.0\tleaf\n", "line 1: the end"),
        ("0\t2\tleaf\n1\t3\tleaf\n", "lines 1 and 2: .* overlap"),
        ("0\tinf\tleaf\n", "not finite"),
    ],
)
def test_audacity_errors_give_the_line(text: str, needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle) as info:
        import_labels(text, "audacity", bag_label="leaf", path="labels.txt")
    assert "labels.txt" in str(info.value)


@pytest.mark.parametrize("windows", [False, True], ids=["lf", "crlf"])
def test_audacity_track_as_audacity_writes_it(windows: bool) -> None:
    text = AUDACITY_TRACK.replace("\n", "\r\n") if windows else AUDACITY_TRACK
    notes: list[str] = []
    back = import_labels(text.encode("utf-8"), "audacity", bag_label="leaf", path="take.txt",
                         warnings=notes)
    assert [(s.start_s, s.end_s, s.label, s.contact) for s in back] == [
        (0.5, 1.25, "leaf", True), (3.0, 4.5, "feuille é", True), (7.0, 8.0, "ambient", False)]
    assert notes == ["take.txt: 2 point labels (start == end) skipped, lines 3, 6: only "
                     "intervals are imported"]


def test_audacity_old_one_time_labels_and_decimal_commas() -> None:
    # Old Audacity: "time<TAB>label" for a point, and a locale's decimal comma.
    notes: list[str] = []
    back = import_labels("1,5\tclick\n2,000000\t3,250000\ttwig\n", "audacity",
                         bag_label="leaf", warnings=notes)
    assert [(s.start_s, s.end_s, s.label) for s in back] == [(2.0, 3.25, "twig")]
    assert notes == ["1 point label (start == end) skipped, line 1: only intervals are "
                     "imported"]

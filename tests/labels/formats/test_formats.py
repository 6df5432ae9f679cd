"""Export and import through the format name (``labels.formats``): round trips for every
format, the checks before any format is written, choosing a format by suffix, and
``contact-viewer labels import`` of the tools' own files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from label_samples import (
    AUDACITY_TRACK,
    PRAAT_INTERVALS,
    PRAAT_LONG,
    SEGS,
    as_praat_writes,
    intervals,
    same_intervals,
)

from contact_viewer.cli import main
from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.formats import FORMATS, export_labels, format_from_path, import_labels
from contact_viewer.labels.store import label_path, load_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.synthetic import BagTruth


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(fmt: str) -> None:
    text = export_labels(SEGS, fmt, duration_s=12.0)
    back = import_labels(text, fmt, bag_label="leaf")
    same_intervals(SEGS, back)
    assert all(seg.source == "manual" for seg in back)


@settings(max_examples=150, deadline=None)
@given(segs=intervals(), fmt=st.sampled_from(FORMATS))
def test_round_trip_property(segs: tuple[Segment, ...], fmt: str) -> None:
    duration = (segs[-1].end_s if segs else 0.0) + 1.0
    back = import_labels(export_labels(segs, fmt, duration_s=duration), fmt, bag_label="leaf")
    same_intervals(segs, back)


def test_export_refuses_bad_input() -> None:
    with pytest.raises(ParameterError, match="unknown label format 'xls'"):
        export_labels(SEGS, "xls")
    with pytest.raises(ParameterError, match="overlaps"):
        export_labels((Segment(0, 2, True, "leaf"), Segment(1, 3, True, "leaf")), "csv")
    with pytest.raises(ParameterError, match="after duration_s"):
        export_labels(SEGS, "csv", duration_s=5.0)


def test_export_refuses_an_interval_under_a_microsecond() -> None:
    with pytest.raises(ParameterError, match=r"segments\[1\] .* shorter than .* \(1 µs\)"):
        export_labels((Segment(0, 1, True, "leaf"), Segment(2.0000001, 2.0000003, True, "leaf")),
                      "audacity")


def test_import_refuses_unknown_format_and_bad_bag_label() -> None:
    with pytest.raises(ParameterError, match="unknown label format"):
        import_labels("", "eaf", bag_label="leaf")
    with pytest.raises(ParameterError, match="bag_label"):
        import_labels("", "csv", bag_label="")


@pytest.mark.parametrize(("name", "fmt"), [("a.csv", "csv"), ("a.TextGrid", "textgrid"),
                                           ("labels.txt", "audacity"), ("b.TSV", "tsv")])
def test_format_from_path(name: str, fmt: str) -> None:
    assert format_from_path(name) == fmt


def test_format_from_path_unknown() -> None:
    with pytest.raises(ParameterError, match="suffix"):
        format_from_path("a.xlsx")


# -- `contact-viewer labels import` of the tools' own files ---------------------------------


@pytest.fixture
def small_bag(make_bag: Callable[..., BagTruth]) -> BagTruth:
    return make_bag(name="probe_leaf1.bag", duration_s=9.0, contacts=((1.0, 2.0),), fps=5.0,
                    width=32, height=24)


def test_labels_import_of_praats_utf16_textgrid_and_an_audacity_track(
        small_bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = tmp_path / "praat.TextGrid"
    grid.write_bytes(as_praat_writes(PRAAT_LONG, windows=True))
    assert main(["labels", "import", str(grid), "--bag", str(small_bag.path),
                 "--labels-dir", str(tmp_path / "labels")]) == 0
    doc = load_labels(label_path(small_bag.path, tmp_path / "labels"), expected_fingerprint=None)
    assert doc is not None
    assert [(s.start_s, s.end_s, s.label) for s in doc.segments] == PRAAT_INTERVALS
    assert doc.history[-1].args["format"] == "textgrid"

    track = tmp_path / "audacity.txt"
    track.write_bytes(AUDACITY_TRACK.replace("\n", "\r\n").encode("utf-8"))
    capsys.readouterr()
    assert main(["labels", "import", str(track), "--bag", str(small_bag.path),
                 "--labels-dir", str(tmp_path / "labels")]) == 0
    err = capsys.readouterr().err
    assert f"{track}: 2 point labels (start == end) skipped, lines 3, 6" in err
    doc = load_labels(label_path(small_bag.path, tmp_path / "labels"), expected_fingerprint=None)
    assert doc is not None
    assert [(s.start_s, s.end_s, s.label) for s in doc.segments] == [
        (0.5, 1.25, "leaf"), (3.0, 4.5, "feuille é"), (7.0, 8.0, "ambient")]


def test_labels_import_of_undecodable_text_is_one_line(
        small_bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    track = tmp_path / "latin1.txt"
    track.write_bytes("0\t1\tfeuill\u00e9\n".encode("latin-1"))
    code = main(["labels", "import", str(track), "--bag", str(small_bag.path),
                 "--labels-dir", str(tmp_path / "labels")])
    err = capsys.readouterr().err
    assert code == LabelFileError.exit_code
    assert err.strip().splitlines() == [
        f"contact-viewer: error: {track}: is not UTF-8 text (byte 10); save it as UTF-8 or UTF-16"]
    assert not (tmp_path / "labels").exists() or not any((tmp_path / "labels").iterdir())

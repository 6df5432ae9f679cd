"""Praat TextGrids (``labels.formats.textgrid``): the tier written (gaps filled, spanning the
duration), read back by praatio, an independent reader; TextGrids as Praat and praatio save
them (long and short, UTF-16, CRLF, several tiers) are read; errors naming the line."""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from label_samples import (
    PRAAT_INTERVALS,
    PRAAT_LONG,
    PRAAT_SHORT_UNICODE,
    SEGS,
    as_praat_writes,
    intervals,
    same_intervals,
)

from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.formats import export_labels, import_labels
from contact_viewer.segments.segment import Segment


def test_textgrid_fills_gaps_and_spans_the_duration() -> None:
    text = export_labels(SEGS, "textgrid", duration_s=12.0)
    assert 'File type = "ooTextFile"' in text and 'name = "contact"' in text
    assert "intervals: size = 6 " in text  # 4 intervals, the 4.25-5.0 gap and 9.12-12 tail
    assert text.count('text = ""') == 2
    assert "xmax = 12 " in text


def test_textgrid_needs_some_length() -> None:
    with pytest.raises(ParameterError, match="duration_s"):
        export_labels((), "textgrid")
    assert "intervals: size = 1 " in export_labels((), "textgrid", duration_s=3.0)


def test_textgrid_gap_under_a_microsecond_is_no_interval() -> None:
    segs = (Segment(0.0, 1.0000001, True, "leaf"), Segment(1.0000003, 2.0, True, "twig"))
    text = export_labels(segs, "textgrid", duration_s=2.0)
    assert "intervals: size = 2 " in text
    assert [(s.start_s, s.end_s) for s in import_labels(text, "textgrid", bag_label="leaf")] == [
        (0.0, 1.0), (1.0, 2.0)]


PRAAT_SHORT = '''File type = "ooTextFile"
Object class = "TextGrid"

0
2.5
<exists>
2
"TextTier"
"clicks"
0
2.5
1
1.0
"click"
"IntervalTier"
"words"
0
2.5
3
0
0.7
""
0.7
1.9
"say ""leaf"""
1.9
2.5
"twig"
'''


def test_textgrid_short_format_and_tier_choice() -> None:
    back = import_labels(PRAAT_SHORT, "textgrid", bag_label="leaf")
    assert [(s.start_s, s.end_s, s.label) for s in back] == [
        (0.7, 1.9, 'say "leaf"'), (1.9, 2.5, "twig")]


def test_textgrid_prefers_the_contact_tier() -> None:
    text = export_labels(SEGS, "textgrid", duration_s=10.0)
    extra = text.replace("size = 1 \nitem []: \n", "size = 2 \nitem []: \n")
    extra += ('    item [2]:\n        class = "IntervalTier" \n        name = "notes" \n'
              "        xmin = 0 \n        xmax = 10 \n        intervals: size = 1 \n"
              '        intervals [1]:\n            xmin = 0 \n            xmax = 10 \n'
              '            text = "note" \n')
    same_intervals(SEGS, import_labels(extra, "textgrid", bag_label="leaf"))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('File type = "ooBinaryFile"', "binary TextGrid"),
        ('File type = "ooTextFile"\nObject class = "Sound"\n', "line 2: not a TextGrid"),
        ('File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
         '"IntervalTier"\n"contact"\n0\n1\n2\n0\n0.5\n"leaf"\n',
         "file ends before an interval's xmin"),
        ('File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
         '"IntervalTier"\n"contact"\n0\n1\n1\n0\n"x"\n"leaf"\n',
         "line 13: expected an interval's xmax"),
        ('File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<absent>\n',
         "no tiers"),
    ],
)
def test_textgrid_errors(text: str, needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle):
        import_labels(text, "textgrid", bag_label="leaf")


# -- against independent oracles: praatio, and files as Praat and Audacity write them --------


def praatio_read(path: Path, *, empty: bool) -> Any:
    from praatio import textgrid  # a test dependency only (the `test` extra)

    return textgrid.openTextgrid(str(path), includeEmptyIntervals=empty, reportingMode="error")


def test_praatio_reads_our_textgrid(tmp_path: Path) -> None:
    path = tmp_path / "probe_leaf1.TextGrid"
    path.write_text(export_labels(SEGS, "textgrid", duration_s=12.0), encoding="utf-8")
    grid = praatio_read(path, empty=True)
    assert grid.tierNames == ("contact",)
    assert (grid.minTimestamp, grid.maxTimestamp) == (0.0, 12.0)
    tier = grid.getTier("contact")
    # The planted intervals, the 4.25-5.0 s gap and the tail to 12 s as empty intervals.
    assert [(e.start, e.end, e.label) for e in tier.entries] == [
        (0.0, 1.5, "ambient"), (1.5, 4.25, "leaf"), (4.25, 5.0, ""), (5.0, 6.0, "ambient"),
        (6.0, 9.123457, "leaf"), (9.123457, 12.0, "")]


@settings(max_examples=150, deadline=None)
@given(segs=intervals())
def test_praatio_reads_any_textgrid_we_export(segs: tuple[Segment, ...]) -> None:
    duration = (segs[-1].end_s if segs else 0.0) + 1.0
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "a.TextGrid"
        path.write_text(export_labels(segs, "textgrid", duration_s=duration), encoding="utf-8")
        # With the empty intervals kept, praatio refuses an interval of zero length and one
        # outside its tier (reportingMode="error").
        grid = praatio_read(path, empty=True)
    assert grid.tierNames == ("contact",)
    assert grid.maxTimestamp == pytest.approx(duration, abs=1e-6)
    tiles = grid.getTier("contact").entries
    # Praat's tier is tiled from its start to its end; the gaps are the empty intervals.
    assert tiles[0].start == grid.minTimestamp and tiles[-1].end == grid.maxTimestamp
    assert all(a.end == b.start for a, b in itertools.pairwise(tiles))
    entries = [e for e in tiles if e.label]
    assert [e.label for e in entries] == [s.label for s in segs]
    for entry, seg in zip(entries, segs, strict=True):
        assert abs(entry.start - seg.start_s) <= 1e-6
        assert abs(entry.end - seg.end_s) <= 1e-6


@pytest.mark.parametrize("windows", [False, True], ids=["lf", "crlf"])
@pytest.mark.parametrize("layout", [PRAAT_LONG, PRAAT_SHORT_UNICODE], ids=["long", "short"])
def test_textgrid_saved_by_praat_as_utf16(layout: str, windows: bool, tmp_path: Path) -> None:
    path = tmp_path / "probe_leaf1.TextGrid"
    path.write_bytes(as_praat_writes(layout, windows=windows))
    assert path.read_bytes()[:4] == b"\xfe\xff\x00F"  # BOM, then "F" of "File type"
    # The fixture is a TextGrid to an independent reader too.
    grid = praatio_read(path, empty=False)
    assert grid.tierNames == ("bell", "contact")
    assert [(round(e.start, 6), round(e.end, 6), e.label)
            for e in grid.getTier("contact").entries] == PRAAT_INTERVALS

    back = import_labels(path.read_bytes(), "textgrid", bag_label="leaf", path=path)
    assert [(s.start_s, s.end_s, s.label) for s in back] == PRAAT_INTERVALS
    assert all(s.contact and s.source == "manual" for s in back)


@pytest.mark.parametrize("fmt", ["long_textgrid", "short_textgrid"])
def test_textgrid_written_by_praatio_is_imported(fmt: str, tmp_path: Path) -> None:
    from praatio import textgrid

    planted = [(0.25, 1.0, "leaf"), (1.0, 2.125, "ambient"), (3.5, 4.75, "trunk ü")]
    grid = textgrid.Textgrid()
    grid.addTier(textgrid.IntervalTier("notes", [(0.0, 5.0, "take 3")], 0.0, 5.0))
    grid.addTier(textgrid.IntervalTier("contact", planted, 0.0, 5.0))
    grid.addTier(textgrid.PointTier("clicks", [(0.5, "click")], 0.0, 5.0))
    path = tmp_path / "praatio.TextGrid"
    grid.save(str(path), format=fmt, includeBlankSpaces=True)

    back = import_labels(path.read_bytes(), "textgrid", bag_label="leaf", path=path)
    assert [(s.start_s, s.end_s, s.label, s.contact) for s in back] == [
        (start, end, label, label != "ambient") for start, end, label in planted]

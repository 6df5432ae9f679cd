"""Export and import: round trips for every format, and clear errors on bad input."""

from __future__ import annotations

import itertools
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contact_viewer.cli import main
from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.formats import (
    FORMATS,
    decode_label_text,
    export_labels,
    format_from_path,
    import_labels,
)
from contact_viewer.labels.store import label_path, load_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.synthetic import BagTruth

SEGS = (
    Segment(0.0, 1.5, False, "ambient"),
    Segment(1.5, 4.25, True, "leaf"),
    Segment(5.0, 6.0, False, "ambient", "manual"),
    Segment(6.0, 9.123457, True, "leaf", "manual"),
)


def _same_intervals(a: tuple[Segment, ...], b: tuple[Segment, ...]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert abs(x.start_s - y.start_s) <= 1e-6
        assert abs(x.end_s - y.end_s) <= 1e-6
        assert (x.label, x.contact) == (y.label, y.contact)


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(fmt: str) -> None:
    text = export_labels(SEGS, fmt, duration_s=12.0)
    back = import_labels(text, fmt, bag_label="leaf")
    _same_intervals(SEGS, back)
    assert all(seg.source == "manual" for seg in back)


@st.composite
def intervals(draw: st.DrawFn) -> tuple[Segment, ...]:
    n = draw(st.integers(0, 12))
    points = sorted(draw(st.lists(st.floats(0, 3600, allow_nan=False), min_size=2 * n,
                                  max_size=2 * n, unique=True)))
    out: list[Segment] = []
    # Intervals apart, touching, or a hair apart (a gap under the formats' 1 µs resolution,
    # as float noise in computed times makes).
    spacing = draw(st.sampled_from(["apart", "touching", "hair"]))
    for i in range(n):
        start, end = points[2 * i], points[2 * i + 1]
        if spacing == "touching" and out:
            start = out[-1].end_s
        elif spacing == "hair" and out:
            start = out[-1].end_s + draw(st.floats(1e-9, 2e-6))
        if end - start < 1e-5:  # below the formats' microsecond resolution
            continue
        label = draw(st.sampled_from(["leaf", "twig", "trunk", "ambient", "unknown", 'a "q"',
                                      "with space", "virgule,comma"]))
        out.append(Segment(start, end, label != "ambient", label,
                           draw(st.sampled_from(["auto", "manual"]))))
    return tuple(out)


@settings(max_examples=150, deadline=None)
@given(segs=intervals(), fmt=st.sampled_from(FORMATS))
def test_round_trip_property(segs: tuple[Segment, ...], fmt: str) -> None:
    duration = (segs[-1].end_s if segs else 0.0) + 1.0
    back = import_labels(export_labels(segs, fmt, duration_s=duration), fmt, bag_label="leaf")
    _same_intervals(segs, back)


def test_csv_layout() -> None:
    text = export_labels(SEGS[:2], "csv")
    assert text.splitlines() == [
        "onset,duration,label,contact,source",
        "0.000000,1.500000,ambient,0,auto",
        "1.500000,2.750000,leaf,1,auto",
    ]


def test_audacity_layout() -> None:
    assert export_labels(SEGS[:2], "audacity") == (
        "0.000000\t1.500000\tambient\n1.500000\t4.250000\tleaf\n")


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


def test_export_refuses_bad_input() -> None:
    with pytest.raises(ParameterError, match="unknown label format 'xls'"):
        export_labels(SEGS, "xls")
    with pytest.raises(ParameterError, match="overlaps"):
        export_labels((Segment(0, 2, True, "leaf"), Segment(1, 3, True, "leaf")), "csv")
    with pytest.raises(ParameterError, match="after duration_s"):
        export_labels(SEGS, "csv", duration_s=5.0)


def test_import_infers_contact_and_resolves_words() -> None:
    text = "0\t1\t\n1\t2\tcontact\n2\t3\tnon-contact\n3\t4\tambient\n4\t5\ttwig\n"
    back = import_labels(text, "audacity", bag_label="trunk")
    assert [(s.label, s.contact) for s in back] == [
        ("trunk", True), ("trunk", True), ("ambient", False), ("ambient", False),
        ("twig", True)]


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


def test_csv_accepts_start_end_and_no_contact_column() -> None:
    text = "start,end,label\n0.5,1.5,leaf\n2,3,ambient\n"
    back = import_labels(text, "csv", bag_label="leaf")
    assert back == (Segment(0.5, 1.5, True, "leaf", "manual"),
                    Segment(2.0, 3.0, False, "ambient", "manual"))


def test_csv_with_byte_order_mark_and_crlf() -> None:
    text = "\ufeffonset,duration,label\r\n0.5,1.0,twig\r\n"
    assert import_labels(text, "csv", bag_label="leaf")[0].end_s == 1.5


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "no header"),
        ("0.5,1.0,leaf\n", "line 1: expected a header"),
        ("onset,duration,label\n0.5,1.0\n", "line 2: 2 columns"),
        ("onset,duration,label\n0.5,x,leaf\n", "line 2: duration time 'x'"),
        ("onset,duration,label,contact\n0.5,1,leaf,maybe\n", "line 2: contact='maybe'"),
        ("onset,duration,label,contact\n0.5,1,ambient,1\n", "line 2: contact=1 contradicts"),
        ("onset,duration,label\n\n0.5,-1,leaf\n", "line 3: the end"),
    ],
)
def test_csv_errors_give_the_line(text: str, needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle):
        import_labels(text, "csv", bag_label="leaf")


def test_json_accepts_a_list_and_a_label_file_shape() -> None:
    items = [{"start_s": 0, "end_s": 1, "label": "leaf"}]
    assert len(import_labels(json.dumps(items), "json", bag_label="leaf")) == 1
    assert len(import_labels(json.dumps({"segments": items, "x": 1}), "json",
                             bag_label="leaf")) == 1


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("{", "line 1: not valid JSON"),
        ('{"a": 1}', "expected a list"),
        ('[{"start_s": 0}]', r"segments\[0\] must be an object"),
        ('[{"start_s": 0, "end_s": 1, "label": "leaf", "contact": 1}]', "contact must be"),
        ('[{"start_s": 2, "end_s": 1, "label": "leaf"}]', r"segments\[0\]: the end"),
    ],
)
def test_json_errors(text: str, needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle):
        import_labels(text, "json", bag_label="leaf")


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
    _same_intervals(SEGS, import_labels(extra, "textgrid", bag_label="leaf"))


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


# -- against independent oracles: praatio, and files as Praat and Audacity write them --------

def _praatio_read(path: Path, *, empty: bool) -> Any:
    from praatio import textgrid  # a test dependency only (the `test` extra)

    return textgrid.openTextgrid(str(path), includeEmptyIntervals=empty, reportingMode="error")


def test_praatio_reads_our_textgrid(tmp_path: Path) -> None:
    path = tmp_path / "probe_leaf1.TextGrid"
    path.write_text(export_labels(SEGS, "textgrid", duration_s=12.0), encoding="utf-8")
    grid = _praatio_read(path, empty=True)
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
        grid = _praatio_read(path, empty=True)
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


#: What Praat's "Save as text file" writes for a TextGrid with a point tier "bell" and an
#: interval tier "contact" (Praat's long text format: a value line ends in a space), and
#: what "Save as short text file" writes for it. Praat prints times with %.15g, or %.17g
#: where 15 digits do not give the number back. (A string a line: the trailing spaces are
#: Praat's.)
PRAAT_LONG = "\n".join((
    'File type = "ooTextFile"',
    'Object class = "TextGrid"',
    "",
    "xmin = 0 ",
    "xmax = 4.5 ",
    "tiers? <exists> ",
    "size = 2 ",
    "item []: ",
    "    item [1]:",
    '        class = "TextTier" ',
    '        name = "bell" ',
    "        xmin = 0 ",
    "        xmax = 4.5 ",
    "        points: size = 1 ",
    "        points [1]:",
    "            number = 0.9 ",
    '            mark = "ding" ',
    "    item [2]:",
    '        class = "IntervalTier" ',
    '        name = "contact" ',
    "        xmin = 0 ",
    "        xmax = 4.5 ",
    "        intervals: size = 5 ",
    "        intervals [1]:",
    "            xmin = 0 ",
    "            xmax = 0.7 ",
    '            text = "" ',
    "        intervals [2]:",
    "            xmin = 0.7 ",
    "            xmax = 1.2345678901234567 ",
    '            text = "écorce" ',
    "        intervals [3]:",
    "            xmin = 1.2345678901234567 ",
    "            xmax = 2.5 ",
    '            text = "" ',
    "        intervals [4]:",
    "            xmin = 2.5 ",
    "            xmax = 3.1 ",
    '            text = "say ""leaf"" 枝" ',
    "        intervals [5]:",
    "            xmin = 3.1 ",
    "            xmax = 4.5 ",
    '            text = "twig" ',
)) + "\n"

PRAAT_SHORT_UNICODE = '''File type = "ooTextFile"
Object class = "TextGrid"

0
4.5
<exists>
2
"TextTier"
"bell"
0
4.5
1
0.9
"ding"
"IntervalTier"
"contact"
0
4.5
5
0
0.7
""
0.7
1.2345678901234567
"écorce"
1.2345678901234567
2.5
""
2.5
3.1
"say ""leaf"" 枝"
3.1
4.5
"twig"
'''

#: The intervals planted in both files (times to the formats' 1 µs).
PRAAT_INTERVALS = [(0.7, 1.234568, "écorce"), (2.5, 3.1, 'say "leaf" 枝'), (3.1, 4.5, "twig")]


def _as_praat_writes(text: str, *, windows: bool) -> bytes:
    """Praat's bytes for a text file with non-ASCII characters: a byte-order mark, then
    UTF-16 big-endian; on Windows every newline is CR LF (melder_writetext.cpp)."""
    if windows:
        text = text.replace("\n", "\r\n")
    return b"\xfe\xff" + text.encode("utf-16-be")


@pytest.mark.parametrize("windows", [False, True], ids=["lf", "crlf"])
@pytest.mark.parametrize("layout", [PRAAT_LONG, PRAAT_SHORT_UNICODE], ids=["long", "short"])
def test_textgrid_saved_by_praat_as_utf16(layout: str, windows: bool, tmp_path: Path) -> None:
    path = tmp_path / "probe_leaf1.TextGrid"
    path.write_bytes(_as_praat_writes(layout, windows=windows))
    assert path.read_bytes()[:4] == b"\xfe\xff\x00F"  # BOM, then "F" of "File type"
    # The fixture is a TextGrid to an independent reader too.
    grid = _praatio_read(path, empty=False)
    assert grid.tierNames == ("bell", "contact")
    assert [(round(e.start, 6), round(e.end, 6), e.label)
            for e in grid.getTier("contact").entries] == PRAAT_INTERVALS

    back = import_labels(path.read_bytes(), "textgrid", bag_label="leaf", path=path)
    assert [(s.start_s, s.end_s, s.label) for s in back] == PRAAT_INTERVALS
    assert all(s.contact and s.source == "manual" for s in back)


def test_utf16_little_endian_and_without_a_mark_are_read() -> None:
    text = PRAAT_SHORT_UNICODE
    for raw in (b"\xff\xfe" + text.encode("utf-16-le"), text.encode("utf-16-le"),
                text.encode("utf-16-be"), b"\xef\xbb\xbf" + text.encode("utf-8")):
        assert decode_label_text(raw) == text


def test_undecodable_bytes_name_the_file() -> None:
    with pytest.raises(LabelFileError, match=r"a\.txt: is not UTF-8 text \(byte 10\)"):
        decode_label_text("0\t1\tfeuill\u00e9".encode("latin-1"), "a.txt")
    with pytest.raises(LabelFileError, match=r"is not UTF-16-BE text \(byte 4\)"):
        decode_label_text(b"\xfe\xff\x00F\xdc\x00", "a.TextGrid")  # a lone low surrogate
    with pytest.raises(LabelFileError, match="binary Praat file"):
        import_labels(b"ooBinaryFile\x08TextGrid\x00\x00", "textgrid", bag_label="leaf")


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


#: An Audacity label track as Audacity exports it: 6-decimal times, a spectral-selection line
#: ("\\", tab, low and high frequency) after each label that has one, a point label (start ==
#: end), UTF-8 text.
AUDACITY_TRACK = (
    "0.500000\t1.250000\tleaf\n"
    "\\\t0.000000\t22050.000000\n"
    "2.000000\t2.000000\tslip\n"
    "3.000000\t4.500000\tfeuille é\n"
    "\\\t120.500000\t5000.000000\n"
    "6.250000\t6.250000\tend\n"
    "7.000000\t8.000000\tnon-contact\n"
)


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


def test_export_refuses_an_interval_under_a_microsecond() -> None:
    with pytest.raises(ParameterError, match=r"segments\[1\] .* shorter than .* \(1 µs\)"):
        export_labels((Segment(0, 1, True, "leaf"), Segment(2.0000001, 2.0000003, True, "leaf")),
                      "audacity")


def test_textgrid_gap_under_a_microsecond_is_no_interval() -> None:
    segs = (Segment(0.0, 1.0000001, True, "leaf"), Segment(1.0000003, 2.0, True, "twig"))
    text = export_labels(segs, "textgrid", duration_s=2.0)
    assert "intervals: size = 2 " in text
    assert [(s.start_s, s.end_s) for s in import_labels(text, "textgrid", bag_label="leaf")] == [
        (0.0, 1.0), (1.0, 2.0)]


# -- `contact-viewer labels import` of the tools' own files ---------------------------------

@pytest.fixture
def small_bag(make_bag: Callable[..., BagTruth]) -> BagTruth:
    return make_bag(name="probe_leaf1.bag", duration_s=9.0, contacts=((1.0, 2.0),), fps=5.0,
                    width=32, height=24)


def test_labels_import_of_praats_utf16_textgrid_and_an_audacity_track(
        small_bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    grid = tmp_path / "praat.TextGrid"
    grid.write_bytes(_as_praat_writes(PRAAT_LONG, windows=True))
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

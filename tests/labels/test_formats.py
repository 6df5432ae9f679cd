"""Export and import: round trips for every format, and clear errors on bad input."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.formats import FORMATS, export_labels, format_from_path, import_labels
from contact_viewer.segments.segment import Segment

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
    touching = draw(st.booleans())
    for i in range(n):
        start, end = points[2 * i], points[2 * i + 1]
        if touching and out:
            start = out[-1].end_s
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
        ("2.0\t2.0\tleaf\n", "line 1: a point label"),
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

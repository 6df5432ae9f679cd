"""CSV, TSV and JSON interval lists (``labels.formats.tables``): the layout written, the
layouts read, errors naming the line."""

from __future__ import annotations

import json

import pytest
from label_samples import SEGS

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.formats import export_labels, import_labels
from contact_viewer.segments.segment import Segment


def test_csv_layout() -> None:
    text = export_labels(SEGS[:2], "csv")
    assert text.splitlines() == [
        "onset,duration,label,contact,source",
        "0.000000,1.500000,ambient,0,auto",
        "1.500000,2.750000,leaf,1,auto",
    ]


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

"""Interval tables: CSV and TSV (``onset,duration,label,contact,source``) and the JSON
interval list (``{"format": "contact-viewer-intervals", ...}``); both carry every field.

Reading, CSV and TSV also accept ``start,end`` or ``start_s,end_s`` columns instead of
``onset,duration`` and no ``contact`` column; JSON also accepts a bare list of intervals or
a whole label file.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable
from typing import Any

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.formats.common import IntervalReader, seconds_text
from contact_viewer.labels.values import TIME_DECIMALS
from contact_viewer.segments.segment import Segment

#: Columns of an exported CSV or TSV, in order (times in seconds).
CSV_COLUMNS = ("onset", "duration", "label", "contact", "source")

#: The ``format`` of an exported JSON interval list.
JSON_FORMAT_NAME = "contact-viewer-intervals"


def export_table(segments: Iterable[Segment], delimiter: str) -> str:
    out = io.StringIO()
    writer = csv.writer(out, delimiter=delimiter, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for s in segments:
        # Duration from the rounded ends, so onset + duration gives back the rounded end
        # exactly and touching intervals still touch after a round trip.
        start, end = round(s.start_s, TIME_DECIMALS), round(s.end_s, TIME_DECIMALS)
        writer.writerow([seconds_text(start), seconds_text(end - start), s.label, int(s.contact), s.source])
    return out.getvalue()


def export_json(segments: Iterable[Segment], duration_s: float | None) -> str:
    doc = {
        "format": JSON_FORMAT_NAME,
        "version": 1,
        "duration_s": duration_s,
        "segments": [s.to_dict() for s in segments],
    }
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"


_TRUE = {"1", "true", "yes", "y", "t", "contact"}
_FALSE = {"0", "false", "no", "n", "f", "non-contact", "ambient"}


def import_table(text: str, delimiter: str, reader: IntervalReader) -> None:
    rows = csv.reader(io.StringIO(text), delimiter=delimiter)
    header: list[str] | None = None
    for row in rows:
        line = rows.line_num
        if not row or all(not cell.strip() for cell in row):
            continue
        if header is None:
            header = [cell.strip().lower() for cell in row]
            if "label" not in header or not (
                {"onset", "duration"} <= set(header) or {"start", "end"} <= set(header)
                    or {"start_s", "end_s"} <= set(header)):
                sep = delimiter
                raise reader.fail(
                    line, f"expected a header with onset{sep}duration{sep}label "
                          f"(or start{sep}end{sep}label), found {sep.join(row)!r}")
            continue
        if len(row) != len(header):
            raise reader.fail(line, f"{len(row)} columns, but the header has {len(header)}")
        cells = dict(zip(header, (cell.strip() for cell in row), strict=True))
        if "onset" in cells and "duration" in cells:
            onset = reader.time(line, cells["onset"], "onset")
            start: Any = onset
            end: Any = onset + reader.time(line, cells["duration"], "duration")
        else:
            start_key, end_key = ("start", "end") if "start" in cells else ("start_s", "end_s")
            start, end = cells[start_key], cells[end_key]
        contact: bool | None = None
        if cells.get("contact", ""):
            word = cells["contact"].lower()
            if word not in _TRUE | _FALSE:
                raise reader.fail(line, f"contact={cells['contact']!r} is not 1/0 or true/false")
            contact = word in _TRUE
        reader.add(line, start, end, cells["label"], contact)
    if header is None:
        raise reader.fail(None, "empty file: no header")


def import_json(text: str, reader: IntervalReader) -> None:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise reader.fail(err.lineno, f"not valid JSON (column {err.colno}: {err.msg})") from err
    items = data.get("segments") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise reader.fail(None, "expected a list of intervals or an object with \"segments\"")
    for i, item in enumerate(items):
        if not isinstance(item, dict) or not {"start_s", "end_s", "label"} <= set(item):
            raise reader.fail(None, f"segments[{i}] must be an object with start_s, end_s, label")
        contact = item.get("contact")
        if contact is not None and not isinstance(contact, bool):
            raise reader.fail(None, f"segments[{i}].contact must be true or false")
        try:
            reader.add(None, item["start_s"], item["end_s"], item["label"], contact)
        except LabelFileError as err:
            raise reader.fail(None, f"segments[{i}]: {err.message}") from err

"""Exporting intervals to other tools' formats, and importing them back.

==========  =======================================================  ==================
format      layout                                                   carries
==========  =======================================================  ==================
csv, tsv    header ``onset,duration,label,contact,source``; onset     all fields
            and duration in seconds (6 decimals), contact 1/0
json        ``{"format": "contact-viewer-intervals", "version": 1,   all fields
            "duration_s": ..., "segments": [...]}``
audacity    label track: ``start<TAB>end<TAB>label``, seconds with   times, label
            6 decimals (Audacity: File > Import > Labels)
textgrid    Praat long text format, one IntervalTier ``contact``;    times, label
            gaps are intervals with empty text, as Praat requires
==========  =======================================================  ==================

``onset,duration,label`` first keeps the CSV readable by tools that take the common
onset/duration event layout (e.g. BIDS events, pandas users); ``contact`` and ``source``
follow so nothing is lost on a round trip.

Importing makes every interval ``source="manual"`` (a person made it, in another tool).
Where a format has no contact column, contact is ``label != "ambient"``. An empty label or
``contact`` means the bag's class; ``non-contact`` / ``no-contact`` / ``noncontact`` mean
``ambient``. CSV and TSV also accept ``start,end`` (or ``start_s,end_s``) instead of
``onset,duration``, and JSON also accepts a bare list of intervals or a whole label file.
Malformed input raises LabelFileError with the line number.

Reading what the tools write (``decode_label_text`` for the bytes, then ``import_labels``):

- Text is UTF-8 (a byte-order mark is ignored) or UTF-16 with a byte-order mark, either byte
  order: Praat saves a TextGrid holding non-ASCII text as UTF-16 (big-endian, with a BOM).
  Line ends may be LF or CRLF (Windows Audacity and Praat write CRLF).
- A TextGrid may be in Praat's long or short text format, with any number of interval and
  point tiers: the tier named ``contact`` is read, else the first interval tier; its empty
  intervals are the gaps.
- An Audacity label track's spectral-selection lines (``\\<TAB>f_low<TAB>f_high``, after the
  label they belong to) are skipped, and so are point labels (start == end, or Audacity's
  old one-time ``time<TAB>label`` line), with a warning: they mark an instant, not an
  interval. A track of point labels only is an error. Times may use a decimal comma, as old
  Audacity versions wrote in some locales.

Exported times are rounded to 1 µs; an interval shorter than that after rounding cannot be
exported (it would be a zero-length interval) and a gap shorter than that is dropped.
"""

from __future__ import annotations

import codecs
import csv
import io
import itertools
import json
import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.values import TIME_DECIMALS, label_problem, segments_problem
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.segment import Segment

#: Formats ``export_labels`` writes and ``import_labels`` reads.
FORMATS: tuple[str, ...] = ("csv", "tsv", "json", "audacity", "textgrid")

#: File suffix -> format, for choosing a format from a file name.
SUFFIXES: dict[str, str] = {
    ".csv": "csv", ".tsv": "tsv", ".json": "json", ".txt": "audacity", ".textgrid": "textgrid",
}

#: Name of the interval tier written to, and preferred when reading, a TextGrid.
TEXTGRID_TIER = "contact"

JSON_FORMAT_NAME = "contact-viewer-intervals"

CSV_COLUMNS = ("onset", "duration", "label", "contact", "source")

_NON_CONTACT_WORDS = {"non-contact", "noncontact", "no-contact", "no contact", "non contact"}


def format_from_path(path: Path | str) -> str:
    """The format for a file name by its suffix (``.txt`` is an Audacity label track)."""
    suffix = Path(path).suffix.lower()
    try:
        return SUFFIXES[suffix]
    except KeyError as err:
        raise ParameterError(
            f"cannot tell the label format of {Path(path).name!r} from its suffix; known: "
            f"{', '.join(SUFFIXES)} (or name the format)"
        ) from err


def _check_format(fmt: str) -> str:
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise ParameterError(f"unknown label format {fmt!r}; known: {', '.join(FORMATS)}")
    return fmt


def _num(x: float) -> str:
    """Seconds with 6 decimals (1 µs)."""
    return f"{round(x, TIME_DECIMALS) + 0.0:.{TIME_DECIMALS}f}"


def _short_num(x: float) -> str:
    """Seconds with up to 6 decimals, trailing zeros dropped (as Praat writes ``0``)."""
    text = _num(x).rstrip("0").rstrip(".")
    return text if text not in ("", "-0") else "0"


# -- export --------------------------------------------------------------------------------

def export_labels(segments: Sequence[Segment], fmt: str, *, duration_s: float | None = None) -> str:
    """Write intervals in another tool's format.

    Args:
        segments: sorted, non-overlapping intervals, seconds.
        fmt: one of ``FORMATS``.
        duration_s: the recording's length, seconds. TextGrid uses it as the tier's end
            (default: the last interval's end); JSON stores it; the others ignore it.

    Raises:
        ParameterError: unknown format, intervals not sorted and disjoint, an interval
            shorter than 1 µs once its ends are rounded to 1 µs, or an interval ends after
            ``duration_s``.
    """
    fmt = _check_format(fmt)
    segments = tuple(segments)
    problem = segments_problem(segments)
    if problem is not None:
        raise ParameterError(f"cannot export: {problem}")
    for i, s in enumerate(segments):
        if _num(s.start_s) == _num(s.end_s):
            raise ParameterError(
                f"cannot export: segments[{i}] [{s.start_s}, {s.end_s}] s is shorter than the "
                f"formats' resolution (1 µs)")
    if duration_s is not None:
        if not math.isfinite(duration_s) or duration_s < 0:
            raise ParameterError(f"duration_s={duration_s!r} must be a finite time >= 0 s")
        if segments and segments[-1].end_s > duration_s + 0.5 * 10 ** -TIME_DECIMALS:
            raise ParameterError(
                f"cannot export: the last interval ends at {segments[-1].end_s} s, after "
                f"duration_s={duration_s} s"
            )
    if fmt in ("csv", "tsv"):
        return _export_table(segments, "," if fmt == "csv" else "\t")
    if fmt == "json":
        return _export_json(segments, duration_s)
    if fmt == "audacity":
        return "".join(f"{_num(s.start_s)}\t{_num(s.end_s)}\t{s.label}\n" for s in segments)
    return _export_textgrid(segments, duration_s)


def _export_table(segments: Iterable[Segment], delimiter: str) -> str:
    out = io.StringIO()
    writer = csv.writer(out, delimiter=delimiter, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for s in segments:
        # Duration from the rounded ends, so onset + duration gives back the rounded end
        # exactly and touching intervals still touch after a round trip.
        start, end = round(s.start_s, TIME_DECIMALS), round(s.end_s, TIME_DECIMALS)
        writer.writerow([_num(start), _num(end - start), s.label, int(s.contact), s.source])
    return out.getvalue()


def _export_json(segments: Iterable[Segment], duration_s: float | None) -> str:
    doc = {
        "format": JSON_FORMAT_NAME,
        "version": 1,
        "duration_s": duration_s,
        "segments": [s.to_dict() for s in segments],
    }
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"


def _praat_string(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def _export_textgrid(segments: Sequence[Segment], duration_s: float | None) -> str:
    xmin = min(0.0, segments[0].start_s) if segments else 0.0
    xmax = duration_s if duration_s is not None else (segments[-1].end_s if segments else 0.0)
    if not xmax > xmin:
        raise ParameterError("cannot export a TextGrid of zero length: pass duration_s")
    # Praat needs the tier tiled from xmin to xmax: fill every gap with an empty interval.
    # Gaps are judged on the times as written (1 µs): a shorter one would be an interval of
    # zero length, which Praat refuses.
    tiles: list[tuple[float, float, str]] = []
    cursor = xmin
    for s in segments:
        if s.start_s > cursor and _num(s.start_s) != _num(cursor):
            tiles.append((cursor, s.start_s, ""))
            cursor = s.start_s
        tiles.append((cursor, s.end_s, s.label))
        cursor = s.end_s
    if xmax > cursor and _num(xmax) != _num(cursor):
        tiles.append((cursor, xmax, ""))
    xmax_text = _short_num(max(xmax, cursor))
    lines = [
        'File type = "ooTextFile"',
        'Object class = "TextGrid"',
        "",
        f"xmin = {_short_num(xmin)} ",
        f"xmax = {xmax_text} ",
        "tiers? <exists> ",
        "size = 1 ",
        "item []: ",
        "    item [1]:",
        '        class = "IntervalTier" ',
        f"        name = {_praat_string(TEXTGRID_TIER)} ",
        f"        xmin = {_short_num(xmin)} ",
        f"        xmax = {xmax_text} ",
        f"        intervals: size = {len(tiles)} ",
    ]
    for i, (start, end, text) in enumerate(tiles, start=1):
        lines += [
            f"        intervals [{i}]:",
            f"            xmin = {_short_num(start)} ",
            f"            xmax = {_short_num(end)} ",
            f"            text = {_praat_string(text)} ",
        ]
    return "\n".join(lines) + "\n"


# -- import --------------------------------------------------------------------------------

_BOMS: tuple[tuple[bytes, str], ...] = (
    (codecs.BOM_UTF8, "utf-8"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
    (codecs.BOM_UTF16_LE, "utf-16-le"),
)


def decode_label_text(raw: bytes, path: Path | str | None = None) -> str:
    """The text of a label file as the tools write it, from its bytes.

    UTF-8, with or without a byte-order mark, or UTF-16 with one (either byte order; Praat
    writes big-endian). UTF-16 without a mark is recognised by its zero bytes.

    Raises:
        LabelFileError: a binary Praat file, or text in neither encoding.
    """
    if raw.startswith(b"ooBinaryFile"):
        raise LabelFileError("binary Praat file: save it from Praat as a text file", path=path)
    encoding, skipped = "utf-8", 0
    for bom, name in _BOMS:
        if raw.startswith(bom):
            encoding, skipped = name, len(bom)
            break
    else:
        # UTF-16 without a mark: ASCII characters leave every other byte zero.
        head = raw[:512]
        if len(head) >= 4 and head.count(0) * 3 >= len(head):
            zeros_odd = head[1::2].count(0) > head[0::2].count(0)
            encoding = "utf-16-le" if zeros_odd else "utf-16-be"
    try:
        return raw[skipped:].decode(encoding)
    except UnicodeDecodeError as err:
        what = "UTF-8" if encoding == "utf-8" else encoding.upper()
        raise LabelFileError(f"is not {what} text (byte {skipped + err.start}); save it as "
                             "UTF-8 or UTF-16", path=path) from err


class _Reader:
    """Collects intervals with the line each came from, and checks them as a whole."""

    def __init__(self, bag_label: str, path: Path | str | None) -> None:
        problem = label_problem(bag_label)
        if problem is not None:
            raise ParameterError(f"bag_label: {problem}")
        self.bag_label = bag_label
        self.path = path
        self.items: list[tuple[int, Segment]] = []
        #: What was read but not imported, for the caller's warnings.
        self.notes: list[str] = []

    def fail(self, line: int | None, message: str) -> LabelFileError:
        where = f"line {line}: " if line is not None else ""
        return LabelFileError(where + message, path=self.path)

    def add(self, line: int | None, start: Any, end: Any, text: Any,
            contact: bool | None = None) -> None:
        start_s, end_s = self.time(line, start, "start"), self.time(line, end, "end")
        if not end_s > start_s:
            raise self.fail(line, f"the end ({end_s} s) must be after the start ({start_s} s)")
        if not isinstance(text, str):
            raise self.fail(line, f"label must be text, found {text!r}")
        label = self.resolve(text)
        problem = label_problem(label)
        if problem is not None:
            raise self.fail(line, problem)
        implied = label != AMBIENT
        if contact is not None and contact != implied:
            raise self.fail(
                line, f"contact={int(contact)} contradicts label {label!r} "
                      f"(ambient is non-contact, every other class is contact)")
        self.items.append((line or 0, Segment(start_s, end_s, implied, label, "manual")))

    def time(self, line: int | None, value: Any, name: str) -> float:
        try:
            if isinstance(value, bool):
                raise ValueError
            x = float(value)
        except (TypeError, ValueError) as err:
            raise self.fail(line, f"{name} time {value!r} is not a number of seconds") from err
        if not math.isfinite(x):
            raise self.fail(line, f"{name} time {value!r} is not finite")
        return round(x, TIME_DECIMALS) + 0.0

    def resolve(self, text: str) -> str:
        word = text.strip()
        if word.lower() in ("", "contact"):
            return self.bag_label
        if word.lower() in _NON_CONTACT_WORDS:
            return AMBIENT
        return word

    def result(self) -> tuple[Segment, ...]:
        items = sorted(self.items, key=lambda item: item[1].start_s)
        for (line_a, a), (line_b, b) in itertools.pairwise(items):
            if b.start_s < a.end_s:
                lines = f"lines {line_a} and {line_b}: " if line_a and line_b else ""
                raise LabelFileError(
                    f"{lines}intervals [{a.start_s}, {a.end_s}] s and [{b.start_s}, "
                    f"{b.end_s}] s overlap", path=self.path)
        return tuple(seg for _, seg in items)


def import_labels(
    text: str | bytes, fmt: str, *, bag_label: str, path: Path | str | None = None,
    warnings: list[str] | None = None,
) -> tuple[Segment, ...]:
    """Read intervals written by another tool (or by ``export_labels``).

    Args:
        text: the file's contents: text (a leading byte-order mark is ignored), or its bytes
            (decoded by ``decode_label_text``: UTF-8, or UTF-16 as Praat writes it).
        fmt: one of ``FORMATS``.
        bag_label: the bag's class, for intervals labelled ``contact`` or left empty.
        path: the file, named in error messages.
        warnings: where to append a note on what was skipped (an Audacity track's point
            labels), naming the file and the lines.

    Returns:
        Sorted intervals, seconds, all ``source="manual"``.

    Raises:
        ParameterError: unknown format or invalid ``bag_label``.
        LabelFileError: malformed input (the message gives the line), overlapping
            intervals, or an interval whose end is not after its start.
    """
    fmt = _check_format(fmt)
    reader = _Reader(bag_label, path)
    if isinstance(text, bytes):
        text = decode_label_text(text, path)
    text = text.removeprefix("\ufeff")
    if fmt in ("csv", "tsv"):
        _import_table(text, "," if fmt == "csv" else "\t", reader)
    elif fmt == "json":
        _import_json(text, reader)
    elif fmt == "audacity":
        _import_audacity(text, reader)
    else:
        _import_textgrid(text, reader)
    if reader.notes and warnings is not None:
        where = f"{path}: " if path is not None else ""
        warnings.extend(where + note for note in reader.notes)
    return reader.result()


_TRUE = {"1", "true", "yes", "y", "t", "contact"}
_FALSE = {"0", "false", "no", "n", "f", "non-contact", "ambient"}


def _import_table(text: str, delimiter: str, reader: _Reader) -> None:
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


def _import_json(text: str, reader: _Reader) -> None:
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


#: A time in seconds as Audacity writes it (after ``_audacity_time``).
_TIME = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _audacity_time(text: str) -> str:
    """A time as Audacity reads it: a decimal point or (old versions, some locales) comma."""
    return text.strip().replace(",", ".")


def _import_audacity(text: str, reader: _Reader) -> None:
    points: list[int] = []
    for line, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        # Audacity writes a label's spectral selection as an extra line
        # "\<TAB>f_low<TAB>f_high" (a backslash cannot start a label's line).
        if raw.startswith("\\"):
            continue
        fields = raw.split("\t")
        if len(fields) < 2:
            raise reader.fail(line, f"expected start<TAB>end<TAB>label, found {raw!r}")
        start_s = reader.time(line, _audacity_time(fields[0]), "start")
        if len(fields) == 2 and _TIME.fullmatch(_audacity_time(fields[1])) is None:
            # Audacity's old one-time label "time<TAB>label": a point, as Audacity reads it.
            points.append(line)
            continue
        end_s = reader.time(line, _audacity_time(fields[1]), "end")
        if start_s == end_s:
            points.append(line)
            continue
        reader.add(line, start_s, end_s, "\t".join(fields[2:]))
    if points:
        n = len(points)
        lines = ("line " if n == 1 else "lines ") + ", ".join(map(str, points[:10])) + \
            (", ..." if n > 10 else "")
        if not reader.items:
            raise reader.fail(None, f"only point labels (start == end, {lines}): no interval "
                                    "to import")
        reader.notes.append(f"{n} point label{'s' * (n > 1)} (start == end) skipped, {lines}: "
                            "only intervals are imported")


_TG_TOKEN = re.compile(
    r'"(?P<str>(?:[^"]|"")*)"'  # a string; "" stands for one quote
    r"|<(?P<flag>exists|absent)>"
    r"|(?P<skip>\[[^\]\n]*\]|[A-Za-z_][\w?]*|![^\n]*)"  # indices, key words, comments
    r"|(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
    r"|(?P<other>\S)"
)


def _textgrid_tokens(text: str) -> list[tuple[int, str, str]]:
    """(line, kind, value) of each string, flag and number; key words and ``=`` skipped.

    Praat's text format (long or short) is, to its reader, just that sequence of values.
    """
    tokens: list[tuple[int, str, str]] = []
    line, last = 1, 0
    for match in _TG_TOKEN.finditer(text):
        line += text.count("\n", last, match.start())
        last = match.start()
        kind = match.lastgroup or "other"
        if kind in ("str", "flag", "num"):
            value = match.group(kind)
            tokens.append((line, kind, value.replace('""', '"') if kind == "str" else value))
    return tokens


def _import_textgrid(text: str, reader: _Reader) -> None:
    if "ooBinaryFile" in text[:40]:
        raise reader.fail(1, "binary TextGrid: save it from Praat as a text file")
    tokens = _textgrid_tokens(text)
    pos = 0

    def take(kind: str, what: str) -> tuple[int, str]:
        nonlocal pos
        if pos >= len(tokens):
            raise reader.fail(tokens[-1][0] if tokens else 1, f"file ends before {what}")
        line, got, value = tokens[pos]
        if got != kind:
            raise reader.fail(line, f"expected {what}, found {value!r}")
        pos += 1
        return line, value

    def count(what: str) -> int:
        line, value = take("num", what)
        try:
            n = int(value)
        except ValueError as err:
            raise reader.fail(line, f"{what} must be a whole number, found {value!r}") from err
        if n < 0:
            raise reader.fail(line, f"{what} must be >= 0, found {n}")
        return n

    line, file_type = take("str", 'File type = "ooTextFile"')
    if file_type != "ooTextFile":
        raise reader.fail(line, f"not a Praat text file (file type {file_type!r})")
    line, object_class = take("str", 'Object class = "TextGrid"')
    if not object_class.startswith("TextGrid"):
        raise reader.fail(line, f"not a TextGrid (object class {object_class!r})")
    take("num", "xmin")
    take("num", "xmax")
    line, flag = take("flag", "tiers? <exists>")
    if flag != "exists":
        raise reader.fail(line, "the TextGrid has no tiers")
    tiers: list[tuple[str, list[tuple[int, str, str, str]]]] = []
    for _ in range(count("the number of tiers")):
        _, tier_class = take("str", "a tier class")
        _, name = take("str", "a tier name")
        take("num", "the tier's xmin")
        take("num", "the tier's xmax")
        entries: list[tuple[int, str, str, str]] = []
        if tier_class == "IntervalTier":
            for _ in range(count("the number of intervals")):
                line, start = take("num", "an interval's xmin")
                _, end = take("num", "an interval's xmax")
                _, label = take("str", "an interval's text")
                entries.append((line, start, end, label))
            tiers.append((name, entries))
        elif tier_class == "TextTier":
            for _ in range(count("the number of points")):
                take("num", "a point's time")
                take("str", "a point's mark")
        else:
            raise reader.fail(tokens[pos - 1][0], f"unknown tier class {tier_class!r}")
    if not tiers:
        raise reader.fail(None, "the TextGrid has no IntervalTier")
    chosen = next((t for t in tiers if t[0] == TEXTGRID_TIER), tiers[0])
    for line, start, end, label in chosen[1]:
        # Empty intervals are the gaps Praat needs to tile the tier, not intervals.
        if label.strip():
            reader.add(line, start, end, label)

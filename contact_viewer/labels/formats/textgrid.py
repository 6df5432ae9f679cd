"""Praat TextGrids: written in the long text format with one IntervalTier ``contact``
(gaps are intervals with empty text, as Praat requires); read in the long or short text
format with any number of interval and point tiers (the ``contact`` tier, else the first
interval tier; its empty intervals are the gaps).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from contact_viewer.errors import ParameterError
from contact_viewer.labels.formats.common import IntervalReader, seconds_text
from contact_viewer.segments.segment import Segment

#: Name of the interval tier written to, and preferred when reading, a TextGrid.
TEXTGRID_TIER = "contact"


def _short_seconds_text(x: float) -> str:
    """Seconds with up to 6 decimals, trailing zeros dropped (as Praat writes ``0``)."""
    text = seconds_text(x).rstrip("0").rstrip(".")
    return text if text not in ("", "-0") else "0"


def _praat_string(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def export_textgrid(segments: Sequence[Segment], duration_s: float | None) -> str:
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
        if s.start_s > cursor and seconds_text(s.start_s) != seconds_text(cursor):
            tiles.append((cursor, s.start_s, ""))
            cursor = s.start_s
        tiles.append((cursor, s.end_s, s.label))
        cursor = s.end_s
    if xmax > cursor and seconds_text(xmax) != seconds_text(cursor):
        tiles.append((cursor, xmax, ""))
    xmax_text = _short_seconds_text(max(xmax, cursor))
    lines = [
        'File type = "ooTextFile"',
        'Object class = "TextGrid"',
        "",
        f"xmin = {_short_seconds_text(xmin)} ",
        f"xmax = {xmax_text} ",
        "tiers? <exists> ",
        "size = 1 ",
        "item []: ",
        "    item [1]:",
        '        class = "IntervalTier" ',
        f"        name = {_praat_string(TEXTGRID_TIER)} ",
        f"        xmin = {_short_seconds_text(xmin)} ",
        f"        xmax = {xmax_text} ",
        f"        intervals: size = {len(tiles)} ",
    ]
    for i, (start, end, text) in enumerate(tiles, start=1):
        lines += [
            f"        intervals [{i}]:",
            f"            xmin = {_short_seconds_text(start)} ",
            f"            xmax = {_short_seconds_text(end)} ",
            f"            text = {_praat_string(text)} ",
        ]
    return "\n".join(lines) + "\n"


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


def import_textgrid(text: str, reader: IntervalReader) -> None:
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

"""What every label format shares: times as text, the text of the bytes the tools write,
and the collector that checks imported intervals (:class:`IntervalReader`).

``IntervalReader`` resolves the words people write for a class (empty or ``contact``: the
bag's class; ``non-contact`` and its spellings: ``ambient``), infers ``contact`` from the
label, rounds times to the label file's microsecond and refuses overlaps, naming the lines.
"""

from __future__ import annotations

import codecs
import itertools
import math
from pathlib import Path
from typing import Any

from contact_viewer.errors import LabelFileError, ParameterError
from contact_viewer.labels.values import TIME_DECIMALS, label_problem
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.segment import Segment

_NON_CONTACT_WORDS = {"non-contact", "noncontact", "no-contact", "no contact", "non contact"}


def seconds_text(x: float) -> str:
    """Seconds with 6 decimals (1 µs)."""
    return f"{round(x, TIME_DECIMALS) + 0.0:.{TIME_DECIMALS}f}"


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


class IntervalReader:
    """Collects imported intervals with the line each came from (seconds, all
    ``source="manual"``), and checks them as a whole (:meth:`result`)."""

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

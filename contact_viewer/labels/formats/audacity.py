"""Audacity label tracks: ``start<TAB>end<TAB>label`` a line, seconds with 6 decimals
(Audacity: File > Import > Labels, File > Export > Labels).

Reading skips the spectral-selection lines (``\\<TAB>f_low<TAB>f_high``) and, with a
warning, point labels (start == end, or the old one-time ``time<TAB>label`` line); times may
use a decimal comma, as old Audacity versions wrote in some locales.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from contact_viewer.labels.formats.common import IntervalReader, seconds_text
from contact_viewer.segments.segment import Segment


def export_audacity(segments: Iterable[Segment]) -> str:
    """The intervals as an Audacity label track (times in seconds)."""
    return "".join(f"{seconds_text(s.start_s)}\t{seconds_text(s.end_s)}\t{s.label}\n"
                   for s in segments)


#: A time in seconds as Audacity writes it (after ``_audacity_time``).
_TIME = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _audacity_time(text: str) -> str:
    """A time as Audacity reads it: a decimal point or (old versions, some locales) comma."""
    return text.strip().replace(",", ".")


def import_audacity(text: str, reader: IntervalReader) -> None:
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

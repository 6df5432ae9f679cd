"""The values a label file holds, and what makes each valid.

Shared by the document (:mod:`.schema`), the reading it records (:mod:`.reading`), the
interval edits (:mod:`.edits`) and the other tools' formats (:mod:`.formats`): interval
times to the microsecond, class names every export format can carry, ISO-8601 UTC times,
and sorted, non-overlapping interval lists. Each ``*_problem`` function returns the first
thing wrong, as one phrase, or None.
"""

from __future__ import annotations

import math
import re
from datetime import UTC, datetime, timedelta
from typing import TypeGuard

from contact_viewer.segments.segment import Segment

#: Where an interval came from: the segmentation, or a person's edit or import.
SOURCES: tuple[str, ...] = ("auto", "manual")

#: Decimal places of interval times in the file (1 µs).
TIME_DECIMALS = 6

# Tabs and newlines would break the Audacity, CSV and TextGrid exports of a label.
_BAD_LABEL_RE = re.compile(r"[\x00-\x1f\x7f]")


def utc_now() -> str:
    """The current time as ISO-8601 UTC with milliseconds, e.g. ``2025-05-01T10:02:03.120Z``."""
    return format_time(datetime.now(UTC))


def format_time(moment: datetime) -> str:
    """``moment`` (timezone-aware) as ISO-8601 UTC with milliseconds and a ``Z`` suffix."""
    return moment.astimezone(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def is_int(value: object) -> bool:
    """``value`` is an int and not a bool (JSON's ``true`` is no count)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: object) -> TypeGuard[int | float]:
    """``value`` is an int or a float and not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def label_problem(label: object) -> str | None:
    """Why ``label`` cannot be an interval's class, or None if it can.

    Any non-empty text without control characters or outer spaces is allowed (a project may
    use classes beyond leaf, twig, trunk, ambient), so that every export format can carry it.
    """
    if not isinstance(label, str) or not label:
        return f"label must be a non-empty string, found {label!r}"
    if _BAD_LABEL_RE.search(label) or label != label.strip():
        return f"label {label!r} has control characters or leading/trailing spaces"
    return None


def time_problem(value: object, name: str) -> str | None:
    """Why ``value`` is not an ISO-8601 UTC time, or None."""
    if not isinstance(value, str):
        return f"{name} must be an ISO-8601 string, found {value!r}"
    try:
        moment = datetime.fromisoformat(value)
    except ValueError:
        return f"{name}={value!r} is not an ISO-8601 time"
    if moment.utcoffset() is None or moment.utcoffset() != timedelta(0):
        return f"{name}={value!r} must be in UTC (end in Z or +00:00)"
    return None


def segments_problem(segments: tuple[Segment, ...]) -> str | None:
    """Why ``segments`` is not a valid sorted, non-overlapping interval list (times in
    seconds), or None."""
    previous: Segment | None = None
    for i, seg in enumerate(segments):
        where = f"segments[{i}]"
        if not (is_number(seg.start_s) and is_number(seg.end_s)):
            return f"{where}: start_s and end_s must be numbers"
        if not (math.isfinite(seg.start_s) and math.isfinite(seg.end_s)):
            return f"{where}: start_s and end_s must be finite"
        if not seg.end_s > seg.start_s:
            return f"{where}: end_s={seg.end_s} must be greater than start_s={seg.start_s}"
        if not isinstance(seg.contact, bool):
            return f"{where}: contact must be true or false, found {seg.contact!r}"
        problem = label_problem(seg.label)
        if problem is not None:
            return f"{where}: {problem}"
        if seg.source not in SOURCES:
            return f"{where}: source={seg.source!r} is not one of {', '.join(SOURCES)}"
        if previous is not None:
            if seg.start_s < previous.start_s:
                return f"{where}: intervals are not sorted (starts at {seg.start_s} s, " \
                       f"before the previous one at {previous.start_s} s)"
            if seg.start_s < previous.end_s:
                return f"{where}: [{seg.start_s}, {seg.end_s}] s overlaps the previous " \
                       f"interval [{previous.start_s}, {previous.end_s}] s"
        previous = seg
    return None

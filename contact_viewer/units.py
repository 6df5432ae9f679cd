"""Time units, defined once for the whole package (bottom floor: imports nothing).

Bag times are int64 nanoseconds on the bag's clock; analysis times are float seconds.
Conversions between a bag's nanoseconds, seconds from its start and audio sample indices
belong to the session's timebase; this module holds only the constants.
"""

from __future__ import annotations

from typing import Final

#: Nanoseconds per second (an int, so int64 ns arithmetic stays exact).
NS_PER_S: Final = 1_000_000_000


def span_text(start_s: float, end_s: float, digits: int = 2, unit: str = " s") -> str:
    """An interval's times for people: ``3.21-4.00 s``; ``-0.19 to 0.61 s`` when the start is
    negative (a time before the bag's first message), where a hyphen would read as a minus.

    Args:
        start_s, end_s: seconds from the bag's start.
        digits: decimals shown.
        unit: appended after the end (``""`` inside a column already titled in seconds).
    """
    joiner = " to " if start_s < 0 else "-"
    return f"{start_s:.{digits}f}{joiner}{end_s:.{digits}f}{unit}"

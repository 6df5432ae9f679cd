"""Header stamps on another clock than the bag's: the threshold and the warning's words."""

from __future__ import annotations

from contact_viewer.units import NS_PER_S

#: Seconds between a header stamp and its receive time beyond which the stamp is taken to be
#: on another clock. Buffering and transport delay a message by well under a second (an
#: 8192-sample buffer at 8 kHz lasts 1 s); a monotonic or unset clock is off by years.
FOREIGN_CLOCK_S = 5.0


def foreign_clock_note(what: str, offset_ns: int, anchor: str) -> str:
    """The warning for stamps ``offset_ns`` from the receive times; ``anchor`` says what was
    done instead."""
    return (f"{what}: header stamps are {offset_ns / NS_PER_S:+.3f} s from the receive times, not "
            f"on the bag's clock (more than {FOREIGN_CLOCK_S:g} s off; a monotonic clock?); "
            f"{anchor}")

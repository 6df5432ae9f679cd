"""Time units, defined once for the whole package (bottom floor: imports nothing).

Bag times are int64 nanoseconds on the bag's clock; analysis times are float seconds.
Conversions between a bag's nanoseconds, seconds from its start and audio sample indices
belong to the session's timebase; this module holds only the constants.
"""

from __future__ import annotations

from typing import Final

#: Nanoseconds per second (an int, so int64 ns arithmetic stays exact).
NS_PER_S: Final = 1_000_000_000

"""The two timelines every entity with time is logged on (``bag_time`` and ``bag_seconds``)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import rerun as rr

from blueprints import paths


def timestamps(t_ns: npt.ArrayLike, start_ns: int) -> list[rr.TimeColumn]:
    """The two time columns of bag times ``t_ns`` (int64 ns): ``bag_time`` (the wall clock)
    and ``bag_seconds`` (seconds from the bag's start ``start_ns``, a duration timeline).

    Every entity with time is logged on both (``indexes=timestamps(...)``); the columns are
    datetime64 / timedelta64 nanoseconds (plain ints would mean seconds).
    """
    t = np.asarray(t_ns, np.int64)
    return [rr.TimeColumn(paths.TIMELINE, timestamp=t.astype("datetime64[ns]")),
            rr.TimeColumn(paths.SECONDS_TIMELINE,
                          duration=(t - np.int64(start_ns)).astype("timedelta64[ns]"))]


def set_time(rec: rr.RecordingStream, t_ns: int, start_ns: int) -> None:
    """Set both timelines (see :func:`timestamps`) for the next ``rec.log`` calls."""
    rec.set_time(paths.TIMELINE, timestamp=np.datetime64(int(t_ns), "ns"))
    rec.set_time(paths.SECONDS_TIMELINE, duration=np.timedelta64(int(t_ns) - int(start_ns), "ns"))

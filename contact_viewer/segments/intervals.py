"""Interval algebra shared by segmentation, force detection and label edits.

Intervals are ``(start, end)`` pairs in seconds (or indices for :func:`runs`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

Interval = tuple[float, float]


def runs(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64]:
    """Start (inclusive) and stop (exclusive) indices of the True runs of ``mask``, shape (K, 2).

    A run still open at the end of the array is closed there, so no run is lost at the end.
    """
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges.reshape(-1, 2).astype(np.int64)


def merge_gaps(intervals: npt.NDArray[np.float64], max_gap_s: float) -> npt.NDArray[np.float64]:
    """Merge (start, end) intervals, sorted by start, whose gap is at most ``max_gap_s``."""
    if len(intervals) == 0:
        return intervals
    merged = [list(intervals[0])]
    for start, end in intervals[1:]:
        if start - merged[-1][1] <= max_gap_s:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return np.asarray(merged, dtype=np.float64)


def union_intervals(intervals: Iterable[Interval]) -> list[Interval]:
    """Sorted, disjoint union of ``(start, end)`` pairs (touching ones are joined)."""
    out: list[list[float]] = []
    for start, end in sorted((float(s), float(e)) for s, e in intervals if e > s):
        if out and start <= out[-1][1]:
            out[-1][1] = max(out[-1][1], end)
        else:
            out.append([start, end])
    return [(s, e) for s, e in out]


def subtract_intervals(a: Iterable[Interval], b: Iterable[Interval]) -> list[Interval]:
    """The parts of the union of ``a`` not covered by ``b``, sorted and disjoint."""
    result: list[Interval] = []
    cut = union_intervals(b)
    for start, end in union_intervals(a):
        cursor = start
        for b_start, b_end in cut:
            if b_end <= cursor or b_start >= end:
                continue
            if b_start > cursor:
                result.append((cursor, b_start))
            cursor = max(cursor, b_end)
            if cursor >= end:
                break
        if cursor < end:
            result.append((cursor, end))
    return result

"""Fixed-length analysis windows over a bag's audio and their ground-truth labels.

Windows lie on a regular grid: window ``k`` covers ``[k * stride_s, k * stride_s + window_s)``
seconds from the first audio sample and is timestamped at its centre. A window that would run
past the end of the audio is skipped, never padded: padding would feed the model made-up
silence (which looks like ``ambient``) and give the window a label the audio does not support.
The last ``< window_s`` seconds of a bag are therefore never classified.

Two labelling rules:

``majority``
    every grid window is returned; ``truth`` is the label of the interval covering at least
    half of the window, else None (unlabeled: in a dead band, a gap, or split evenly between
    intervals). Unlabeled windows are still predicted but excluded from metrics.
``inside``
    only windows lying entirely inside one labelled interval are returned (training-data
    export: no window straddles a contact onset).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from contact_viewer.errors import ParameterError
from contact_viewer.segments.classes import CLASSES
from contact_viewer.segments.segment import Segment

#: Slack for float comparisons of times, seconds (far below one sample at 48 kHz).
_EPS_S = 1e-9

WindowRule = Literal["majority", "inside"]


@dataclass(frozen=True)
class Window:
    """One analysis window.

    Attributes:
        index: position on the stride grid (``start_s == index * stride_s``); stable across
            rules, so an ``inside`` window and a ``majority`` window with the same index are
            the same stretch of audio.
        start_s: start, seconds from the first audio sample.
        end_s: end (exclusive), seconds; ``end_s - start_s == window_s``.
        center_s: the window's timestamp, seconds.
        truth: ground-truth class, or None when unlabeled.
        segment: index into the ``segments`` given to :func:`plan_windows` of the interval
            that supplied ``truth``, or None.
    """

    index: int
    start_s: float
    end_s: float
    center_s: float
    truth: str | None
    segment: int | None

    def sample_range(self, sr: float) -> tuple[int, int]:
        """First sample (inclusive) and the sample after the last, at ``sr`` Hz.

        The length is always ``round(window_s * sr)`` so every window has the same shape.
        """
        start = round(self.start_s * sr)
        return start, start + round((self.end_s - self.start_s) * sr)


def plan_windows(
    duration_s: float,
    segments: Sequence[Segment],
    *,
    window_s: float = 0.8,
    stride_s: float = 0.4,
    rule: WindowRule = "majority",
    classes: Sequence[str] | None = CLASSES,
) -> list[Window]:
    """Place fixed windows over ``duration_s`` seconds of audio and label them.

    Args:
        duration_s: audio length, seconds (>= 0).
        segments: labelled intervals, seconds from the first audio sample; any order, should
            not overlap (if they do, the one covering more of a window wins).
        window_s: window length, seconds (> 0; the paper uses 0.8).
        stride_s: hop between window starts, seconds (> 0; 0.4 = 50 % overlap).
        rule: ``majority`` or ``inside`` (see the module docstring).
        classes: labels accepted as truth; an interval with any other label (e.g.
            ``unknown``) labels nothing. None accepts every label.

    Returns:
        Windows sorted by start. Those running past ``duration_s`` are skipped.

    Raises:
        ParameterError: for a non-positive window or stride, a negative duration or an
            unknown rule.
    """
    if not window_s > 0:
        raise ParameterError(f"window_s={window_s!r} must be > 0 seconds")
    if not stride_s > 0:
        raise ParameterError(f"stride_s={stride_s!r} must be > 0 seconds")
    if not duration_s >= 0:
        raise ParameterError(f"duration_s={duration_s!r} must be >= 0 seconds")
    if rule not in ("majority", "inside"):
        raise ParameterError(f"rule={rule!r} is unknown; known: majority, inside")

    n = int(np.floor((duration_s - window_s + _EPS_S) / stride_s)) + 1
    if n <= 0:
        return []
    starts = np.arange(n, dtype=np.float64) * stride_s
    ends = starts + window_s

    accepted = set(classes) if classes is not None else None
    usable = [(i, s) for i, s in enumerate(segments)
              if accepted is None or s.label in accepted]

    # Overlap of every window with every usable interval, shape (n, K): vectorised because a
    # long bag has thousands of windows and this runs on every edit of the labels.
    best_seg = np.full(n, -1, dtype=np.int64)
    if usable:
        seg_start = np.array([s.start_s for _, s in usable])
        seg_end = np.array([s.end_s for _, s in usable])
        overlap = np.clip(np.minimum(ends[:, None], seg_end[None, :])
                          - np.maximum(starts[:, None], seg_start[None, :]), 0.0, None)
        best = np.argmax(overlap, axis=1)
        best_overlap = overlap[np.arange(n), best]
        if rule == "majority":
            half = overlap >= window_s / 2 - _EPS_S
            ok = best_overlap >= window_s / 2 - _EPS_S
            # Split exactly in half between two different labels: no majority, unlabeled.
            labels = np.array([s.label for _, s in usable])
            other = half & (labels[None, :] != labels[best][:, None])
            ok &= ~other.any(axis=1)
        else:
            ok = (seg_start[best] <= starts + _EPS_S) & (seg_end[best] >= ends - _EPS_S)
        best_seg = np.where(ok, best, -1)

    windows: list[Window] = []
    for k in range(n):
        j = int(best_seg[k])
        if rule == "inside" and j < 0:
            continue
        seg_index, seg = usable[j] if j >= 0 else (None, None)
        start = float(starts[k])
        windows.append(Window(
            index=k,
            start_s=start,
            end_s=start + window_s,
            center_s=start + window_s / 2,
            truth=seg.label if seg is not None else None,
            segment=seg_index,
        ))
    return windows

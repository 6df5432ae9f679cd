"""Fixed-length analysis windows over a bag's audio and their ground-truth labels.

Windows lie on a regular grid: window ``k`` covers ``[k * stride_s, k * stride_s + window_s)``
seconds from the first audio sample and is timestamped at its centre. A window that would run
past the end of the audio is skipped, never padded: padding would feed the model made-up
silence (which looks like ``ambient``) and give the window a label the audio does not support.
The last ``< window_s`` seconds of a bag are therefore never classified.

Every grid window is returned; the rule only decides which of them get a ``truth`` (the
others are unlabeled: predicted, but neither trained on, exported nor scored). Coverage is
counted **per class**: the seconds of the window covered by the union of all intervals of
that class, so a window split over two adjacent fragments of one class (an interval split by
an edit, two label-file entries) counts the fragments together.

``majority``
    ``truth`` is the class covering at least half of the window, unless another class also
    covers half (an even split: no majority). Dead bands and gaps count for no class.
``inside``
    ``truth`` is the class covering the whole window (no onset, dead band or gap in it).

``dataset``, ``train`` and ``evaluate`` all label windows with this one function (through
the bag session's window plan, ``session.windows``) and take the rule from ``--window-rule``;
:data:`DEFAULT_WINDOW_RULE` is the default of all three.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import check_parameters, one_of
from contact_viewer.segments.classes import CLASSES
from contact_viewer.segments.segment import Segment

#: Slack for float comparisons of times, seconds (far below one sample at 48 kHz).
_EPS_S = 1e-9

WindowRule = Literal["majority", "inside"]

#: The rules, in the order the command line lists them.
WINDOW_RULES: Final[tuple[WindowRule, ...]] = ("majority", "inside")

#: The default rule of ``dataset``, ``train`` and ``evaluate``. Measured with
#: ``benchmarks/window_rule.py`` (``features`` model trained on 12 generated probe bags,
#: evaluated on 6 generated robot bags, 3 seeds): macro F1 on the robot bags 0.969 trained
#: with ``majority`` against 0.480 trained with ``inside`` (scored by ``majority``), 1.000
#: against 0.564 scored by ``inside``. A model that never saw a window across an onset calls
#: the robot's ambient windows contact.
DEFAULT_WINDOW_RULE: Final[WindowRule] = "majority"


@dataclass(frozen=True)
class Window:
    """One analysis window.

    Attributes:
        index: position on the stride grid (``start_s == index * stride_s``); the same for
            every rule.
        start_s: start, seconds from the first audio sample.
        end_s: end (exclusive), seconds; ``end_s - start_s == window_s``.
        center_s: the window's timestamp, seconds.
        truth: ground-truth class, or None when unlabeled.
        segment: index into the ``segments`` given to :func:`plan_windows` of the interval of
            class ``truth`` that overlaps the window most, or None when unlabeled.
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


def _union(starts: npt.NDArray[np.float64], ends: npt.NDArray[np.float64]
           ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Sorted, merged intervals covering the same time as the given ones."""
    order = np.argsort(starts, kind="stable")
    out_s: list[float] = []
    out_e: list[float] = []
    for s, e in zip(starts[order].tolist(), ends[order].tolist(), strict=True):
        if out_e and s <= out_e[-1]:
            out_e[-1] = max(out_e[-1], e)
        else:
            out_s.append(s)
            out_e.append(e)
    return np.array(out_s), np.array(out_e)


def _overlap(starts: npt.NDArray[np.float64], ends: npt.NDArray[np.float64],
             seg_start: npt.NDArray[np.float64], seg_end: npt.NDArray[np.float64]
             ) -> npt.NDArray[np.float64]:
    """Seconds of overlap of every window with every interval, shape (n, K)."""
    overlap: npt.NDArray[np.float64] = np.clip(
        np.minimum(ends[:, None], seg_end[None, :])
        - np.maximum(starts[:, None], seg_start[None, :]), 0.0, None)
    return overlap


def window_truths(starts: npt.NDArray[np.float64], ends: npt.NDArray[np.float64],
                  segments: Sequence[Segment], *, rule: WindowRule = DEFAULT_WINDOW_RULE,
                  classes: Sequence[str] | None = CLASSES
                  ) -> tuple[list[str | None], list[int | None]]:
    """The truth of windows ``starts``..``ends`` (seconds, the same clock as ``segments``)
    under ``rule``, and the index in ``segments`` of the truth's interval overlapping each
    most (None where a window has no truth). ``classes`` as :func:`plan_windows`.
    """
    n = starts.size
    window_s = ends - starts
    accepted = set(classes) if classes is not None else None
    usable = [(i, s) for i, s in enumerate(segments)
              if accepted is None or s.label in accepted]
    labels = sorted({s.label for _, s in usable})

    # Per class: seconds of each window covered by the class's intervals (their union), and
    # the class's interval overlapping each window most. Vectorised over windows because a
    # long bag has thousands of them and this runs on every edit of the labels.
    cover = np.zeros((n, len(labels)), dtype=np.float64)
    nearest = np.full((n, len(labels)), -1, dtype=np.int64)
    for c, label in enumerate(labels):
        members = [(i, s) for i, s in usable if s.label == label]
        seg_start = np.array([s.start_s for _, s in members], dtype=np.float64)
        seg_end = np.array([s.end_s for _, s in members], dtype=np.float64)
        overlap = _overlap(starts, ends, seg_start, seg_end)
        nearest[:, c] = np.array([i for i, _ in members])[np.argmax(overlap, axis=1)]
        cover[:, c] = _overlap(starts, ends, *_union(seg_start, seg_end)).sum(axis=1)

    winner = np.full(n, -1, dtype=np.int64)
    if labels:
        best = np.argmax(cover, axis=1)
        best_cover = cover[np.arange(n), best]
        if rule == "majority":
            # At least half, and no other class with half as well (an exact even split).
            halves = (cover >= window_s[:, None] / 2 - _EPS_S).sum(axis=1)
            ok = (best_cover >= window_s / 2 - _EPS_S) & (halves == 1)
        else:
            ok = best_cover >= window_s - _EPS_S
        winner = np.where(ok, best, -1)

    truth = [labels[int(c)] if c >= 0 else None for c in winner]
    segment = [int(nearest[k, c]) if c >= 0 else None for k, c in enumerate(winner.tolist())]
    return truth, segment


def plan_windows(
    duration_s: float,
    segments: Sequence[Segment],
    *,
    window_s: float = 0.8,
    stride_s: float = 0.4,
    rule: WindowRule = DEFAULT_WINDOW_RULE,
    classes: Sequence[str] | None = CLASSES,
) -> list[Window]:
    """Place fixed windows over ``duration_s`` seconds of audio and label them.

    Args:
        duration_s: audio length, seconds (>= 0).
        segments: labelled intervals, seconds from the first audio sample; any order.
            Overlapping intervals of one class are counted once (their union).
        window_s: window length, seconds (> 0; the paper uses 0.8).
        stride_s: hop between window starts, seconds (> 0; 0.4 = 50 % overlap).
        rule: ``majority`` or ``inside`` (see the module docstring).
        classes: labels accepted as truth; an interval with any other label (e.g.
            ``unknown``) labels nothing and covers nothing. None accepts every label.

    Returns:
        Every grid window, sorted by start, with its truth or None. Those running past
        ``duration_s`` are skipped.

    Raises:
        ParameterError: for a non-positive window or stride, a negative duration or an
            unknown rule.
    """
    check_parameters([
        ("window_s", window_s, window_s > 0, "> 0 seconds"),
        ("stride_s", stride_s, stride_s > 0, "> 0 seconds"),
        ("duration_s", duration_s, duration_s >= 0, ">= 0 seconds"),
        ("rule", rule, rule in WINDOW_RULES, one_of(WINDOW_RULES)),
    ])

    n = int(np.floor((duration_s - window_s + _EPS_S) / stride_s)) + 1
    if n <= 0:
        return []
    starts = np.arange(n, dtype=np.float64) * stride_s
    ends = starts + window_s

    truth, segment = window_truths(starts, ends, segments, rule=rule, classes=classes)

    windows: list[Window] = []
    for k in range(n):
        start = float(starts[k])
        windows.append(Window(index=k, start_s=start, end_s=start + window_s,
                              center_s=start + window_s / 2, truth=truth[k],
                              segment=segment[k]))
    return windows

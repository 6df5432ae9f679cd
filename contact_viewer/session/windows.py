"""A bag's window plan: fixed windows over its audio, their truth and their camera frames.

One plan serves ``dataset``, ``train``, ``evaluate`` and the viewer's model pass:

- the windows lie on the stride grid of ``segments.windows.plan_windows`` (seconds from the
  first audio sample), their truth given by the window rule from the bag's intervals
  (seconds from the bag's first message, shifted through the session's
  :class:`~contact_viewer.session.timebase.Timebase`);
- each window's camera frame is the primary camera's frame nearest its centre on the bag's
  clock (:func:`nearest_indices`, the one nearest-frame rule: ties go to the earlier frame),
  found from the frame *times* the first pass over the bag kept, and none when the nearest
  is more than ``max_frame_gap_s`` from the centre;
- the frames themselves are read in a second pass only when asked for
  (:meth:`WindowPlan.stream_frames` hands each wanted frame to a sink once;
  :class:`PlanFrames` keeps them for a model, read on first use so a cache hit reads none).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ParameterError
from contact_viewer.segments.classes import CLASSES
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import (
    DEFAULT_WINDOW_RULE,
    WINDOW_RULES,
    Window,
    WindowRule,
    plan_windows,
)
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.frames import frame_rgb
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.types import ImageFrame
from contact_viewer.units import NS_PER_S

#: A window with no camera frame closer than this to its centre has no image, seconds.
DEFAULT_MAX_FRAME_GAP_S: Final = 0.5

#: Where a session's intervals came from: its label file, the automatic segmentation, or a
#: caller (``BagSession.use_segments``).
TruthSource = Literal["label_file", "segmentation", "given"]

#: No frame (no camera, or none within the gap), in :attr:`WindowPlan.frame_times_ns`.
NO_FRAME: Final = -1


def nearest_indices(times_ns: npt.ArrayLike, targets_ns: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Index of the element of sorted ``times_ns`` nearest each target (ties: the earlier).

    Args:
        times_ns: sorted, non-empty int64 nanoseconds (integers avoid float ties).
        targets_ns: the times to match, int64 ns, any order and shape.
    """
    times = np.asarray(times_ns, dtype=np.int64)
    targets = np.asarray(targets_ns, dtype=np.int64)
    if times.size == 0:
        raise ParameterError("nearest_indices needs at least one time")
    right = np.clip(np.searchsorted(times, targets, side="left"), 0, times.size - 1)
    left = np.clip(right - 1, 0, times.size - 1)
    use_left = np.abs(targets - times[left]) <= np.abs(times[right] - targets)
    return np.where(use_left, left, right).astype(np.int64)


def nearest_frame_times(frame_times_ns: npt.ArrayLike, targets_ns: npt.ArrayLike,
                        max_gap_s: float | None = DEFAULT_MAX_FRAME_GAP_S
                        ) -> npt.NDArray[np.int64]:
    """The time of the frame nearest each target, :data:`NO_FRAME` where none is within
    ``max_gap_s`` seconds (None: no limit) or there are no frames. Int64 ns in and out."""
    frames = np.asarray(frame_times_ns, dtype=np.int64)
    targets = np.asarray(targets_ns, dtype=np.int64)
    if frames.size == 0 or targets.size == 0:
        return np.full(targets.shape, NO_FRAME, dtype=np.int64)
    picked = frames[nearest_indices(frames, targets)]
    if max_gap_s is None:
        return picked
    gap_ns = round(max_gap_s * NS_PER_S)
    return np.where(np.abs(picked - targets) <= gap_ns, picked, NO_FRAME).astype(np.int64)


@dataclass
class WindowPlan:
    """The windows of one bag with their truth and nearest camera frames.

    Attributes:
        bag: the bag.
        windows: every grid window in order, seconds from the first audio sample, truth by
            ``rule`` (None: unlabeled); windows past the last sample are skipped.
        timebase: the bag's timebase (window times -> bag ns, seconds from the bag's start).
        segments: the truth intervals, seconds from the bag's first message.
        truth_source: where ``segments`` came from.
        window_s, stride_s: the grid, seconds.
        rule: the window rule that gave the truth.
        frame_times_ns: per window, bag time of its camera frame, or :data:`NO_FRAME`.
        image_topic: the camera the frames are from, or None (no camera).
        max_frame_gap_s: the gap beyond which a window has no frame, seconds.
        read: how the bag is read (the second pass for frames reads it the same way).
    """

    bag: Path
    windows: list[Window]
    timebase: Timebase
    segments: tuple[Segment, ...]
    truth_source: TruthSource
    window_s: float
    stride_s: float
    rule: WindowRule
    frame_times_ns: npt.NDArray[np.int64]
    image_topic: str | None
    max_frame_gap_s: float | None
    read: ReadOptions = field(default_factory=ReadOptions)

    def __len__(self) -> int:
        return len(self.windows)

    @property
    def truth(self) -> list[str | None]:
        """Ground-truth class per window, None where the rule gives none."""
        return [w.truth for w in self.windows]

    @property
    def labelled(self) -> list[int]:
        """Indices of the windows that have a truth."""
        return [i for i, w in enumerate(self.windows) if w.truth is not None]

    def centres_ns(self) -> npt.NDArray[np.int64]:
        """Window centres on the bag's clock, int64 ns."""
        return self.timebase.audio_s_to_ns(np.array([w.center_s for w in self.windows],
                                                    dtype=np.float64))

    def bag_span_s(self, i: int) -> tuple[float, float]:
        """Window ``i``'s start and end, seconds from the bag's first message."""
        w = self.windows[i]
        return self.timebase.audio_s_to_s(w.start_s), self.timebase.audio_s_to_s(w.end_s)

    @property
    def n_without_frame(self) -> int:
        """Windows with no frame within the gap (all of them without a camera)."""
        return int(np.count_nonzero(self.frame_times_ns == NO_FRAME))

    def stream_frames(self, sink: Callable[[int, ImageFrame], None],
                      indices: Sequence[int] | None = None) -> set[int]:
        """Read the bag once more and hand each wanted frame to ``sink`` as it is read.

        Args:
            sink: called with (frame time ns, frame) once per distinct wanted frame; the
                frame is not kept here.
            indices: the windows whose frames are wanted; None = all.

        Returns:
            The wanted frame times the pass did not deliver (a damaged tail), empty when
            all were found.
        """
        from contact_viewer.streams.read import read_bag

        picks = self.frame_times_ns if indices is None else self.frame_times_ns[list(indices)]
        wanted = {int(t) for t in picks.tolist() if t != NO_FRAME}
        if not wanted or self.image_topic is None:
            return wanted
        topic = self.image_topic

        def on_frame(frame: ImageFrame) -> None:
            if frame.topic == topic and frame.t_ns in wanted:
                wanted.discard(frame.t_ns)
                sink(frame.t_ns, frame)

        read_bag(self.bag, self.read, frame_sink=on_frame)
        return wanted

    def frame_source(self) -> PlanFrames:
        """The frames of the windows for a model, read on first use."""
        return PlanFrames(self)


class PlanFrames:
    """A ``frame_at(t_s)`` (seconds from the first audio sample) over a plan's windows.

    The frames of every window are read in one more pass on the first call and kept (one
    per distinct frame), so a model's cache hit never reads a frame. A time that is not a
    window centre gets the frame of the nearest window centre.
    """

    def __init__(self, plan: WindowPlan) -> None:
        self.plan = plan
        self.centres_ns = plan.centres_ns()
        self._index = {int(t): i for i, t in enumerate(self.centres_ns.tolist())}
        self.frames: dict[int, ImageFrame] | None = None
        self._rgb: dict[int, npt.NDArray[np.uint8]] = {}

    @property
    def loaded(self) -> bool:
        """Whether the frame pass has run."""
        return self.frames is not None

    def load(self) -> dict[int, ImageFrame]:
        """Read the frames (once)."""
        if self.frames is None:
            kept: dict[int, ImageFrame] = {}

            def keep(t_ns: int, frame: ImageFrame) -> None:
                kept[t_ns] = frame

            self.plan.stream_frames(keep)
            self.frames = kept
        return self.frames

    def rgb(self, i: int) -> npt.NDArray[np.uint8] | None:
        """Window ``i``'s frame as (H, W, 3) uint8 RGB, or None (decoded once per frame)."""
        t = int(self.plan.frame_times_ns[i])
        frames = self.load()
        if t == NO_FRAME or t not in frames:
            return None
        if t not in self._rgb:
            self._rgb[t] = frame_rgb(frames[t])
        return self._rgb[t]

    def __call__(self, t_s: float) -> npt.NDArray[np.uint8] | None:
        """The frame of the window centred at ``t_s`` seconds after the first audio sample."""
        t_ns = self.plan.timebase.audio_s_to_ns(t_s)
        i = self._index.get(t_ns)
        if i is None:  # not a window centre: the nearest one
            if not len(self.centres_ns):
                return None
            i = int(np.argmin(np.abs(self.centres_ns - t_ns)))
        return self.rgb(i)


def plan_bag_windows(bag: Path, timebase: Timebase, duration_s: float,
                     segments: Sequence[Segment], truth_source: TruthSource, *,
                     window_s: float, stride_s: float, rule: WindowRule = DEFAULT_WINDOW_RULE,
                     classes: Sequence[str] | None = CLASSES,
                     frame_times_ns: npt.ArrayLike = (), image_topic: str | None = None,
                     max_frame_gap_s: float | None = DEFAULT_MAX_FRAME_GAP_S,
                     read: ReadOptions | None = None) -> WindowPlan:
    """The window plan of a bag (``BagSession.window_plan`` calls this with its own parts).

    Args:
        bag: the bag.
        timebase: its timebase.
        duration_s: decoded audio, seconds (0 without audio: no windows).
        segments: truth intervals, seconds from the bag's first message.
        truth_source: where they came from.
        window_s, stride_s: the grid, seconds (> 0).
        rule: ``majority`` or ``inside``.
        classes: labels accepted as truth (others, e.g. ``unknown``, label nothing).
        frame_times_ns: the primary camera's frame times, sorted int64 ns.
        image_topic: that camera's topic.
        max_frame_gap_s: no frame beyond this from a window's centre, seconds; None = no
            limit.
        read: how the bag is read (for the frame pass).

    Raises:
        ParameterError: window or stride not > 0, or an unknown rule.
    """
    if rule not in WINDOW_RULES:
        raise ParameterError(f"window rule {rule!r} is unknown; known: {', '.join(WINDOW_RULES)}")
    segments = tuple(segments)
    windows: list[Window] = []
    if duration_s > 0:
        windows = plan_windows(duration_s, timebase.segments_to_audio_s(segments),
                               window_s=window_s, stride_s=stride_s, rule=rule,
                               classes=classes)
    plan = WindowPlan(bag=Path(bag), windows=windows, timebase=timebase, segments=segments,
                      truth_source=truth_source, window_s=window_s, stride_s=stride_s,
                      rule=rule, frame_times_ns=np.zeros(0, np.int64), image_topic=image_topic,
                      max_frame_gap_s=max_frame_gap_s, read=read or ReadOptions())
    plan.frame_times_ns = nearest_frame_times(frame_times_ns, plan.centres_ns(),
                                              max_frame_gap_s)
    return plan

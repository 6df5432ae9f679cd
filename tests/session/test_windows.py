"""The one nearest-frame rule and the window plan's edges (no audio, bad settings)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from contact_viewer.errors import ParameterError
from contact_viewer.segments.segment import Segment
from contact_viewer.session.timebase import Timebase
from contact_viewer.session.windows import (
    NO_FRAME,
    nearest_frame_times,
    nearest_indices,
    plan_bag_windows,
)


def test_nearest_indices_ties_go_to_the_earlier() -> None:
    times = np.array([0, 10, 20], np.int64)
    assert nearest_indices(times, [-5, 4, 5, 6, 25, 15]).tolist() == [0, 0, 0, 1, 2, 1]
    with pytest.raises(ParameterError):
        nearest_indices([], [1])


def test_nearest_frame_times_within_the_gap() -> None:
    frames = np.array([1_000_000_000, 1_040_000_000, 1_080_000_000], np.int64)
    got = nearest_frame_times(frames, [1_000_000_000, 1_019_000_000, 1_020_000_000,
                                       1_030_000_000, 1_600_000_000], max_gap_s=0.01)
    # 19 ms and 20 ms (a tie: the earlier frame) are more than 10 ms from any frame.
    assert got.tolist() == [1_000_000_000, NO_FRAME, NO_FRAME, 1_040_000_000, NO_FRAME]
    tied = nearest_frame_times(frames, [1_020_000_000, 1_600_000_000], max_gap_s=None)
    assert tied.tolist() == [1_000_000_000, 1_080_000_000]
    assert nearest_frame_times([], [5, 6]).tolist() == [NO_FRAME, NO_FRAME]


def test_plan_without_audio_or_camera() -> None:
    tb = Timebase(start_ns=0, audio_start_ns=0)
    plan = plan_bag_windows(Path("x.bag"), tb, 0.0, [Segment(0, 5, True, "leaf")],
                            "given", window_s=0.8, stride_s=0.4)
    assert len(plan) == 0 and plan.frame_times_ns.shape == (0,)
    tb = Timebase(start_ns=0, audio_start_ns=500_000_000, sample_rate=8000)
    plan = plan_bag_windows(Path("x.bag"), tb, 2.0, [Segment(0.5, 2.5, True, "leaf")],
                            "given", window_s=0.8, stride_s=0.4)
    assert [w.truth for w in plan.windows] == ["leaf"] * 4  # 0-0.8 ... 1.2-2.0 of the audio
    assert plan.n_without_frame == 4 and plan.frame_source()(0.4) is None
    assert plan.centres_ns().tolist() == [900_000_000, 1_300_000_000, 1_700_000_000,
                                          2_100_000_000]
    with pytest.raises(ParameterError, match="window rule"):
        plan_bag_windows(Path("x.bag"), tb, 2.0, [], "given", window_s=0.8, stride_s=0.4,
                         rule="most")  # type: ignore[arg-type]

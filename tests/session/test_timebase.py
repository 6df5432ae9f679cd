"""Timebase: bag ns <-> seconds from the bag's start <-> audio samples, against values worked
out by hand, and against real bags whose first audio sample lies before / after the bag's
first message."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from contact_viewer.errors import StreamError
from contact_viewer.segments.segment import Segment
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth

# The bag starts at 10 s on its clock; the audio's first sample 0.25 s earlier (a buffer
# whose receive time marks its end), at 8 kHz: sample 2000 is the bag's first message.
TB = Timebase(start_ns=10_000_000_000, audio_start_ns=9_750_000_000, sample_rate=8000)


def test_offset_and_bag_seconds() -> None:
    assert TB.audio_offset_s == -0.25
    assert TB.to_s(12_500_000_000) == 2.5
    assert TB.to_s(10_000_000_000) == 0.0
    assert TB.to_s(9_750_000_000) == -0.25
    assert TB.to_ns(2.5) == 12_500_000_000
    assert TB.to_ns(-0.25) == 9_750_000_000
    assert TB.to_ns(0.000_000_001_4) == 10_000_000_001  # nearest nanosecond
    assert TB.to_ns(0.000_000_001_6) == 10_000_000_002


def test_samples() -> None:
    assert TB.sample_to_s(0) == -0.25
    assert TB.sample_to_s(2000) == 0.0
    assert TB.sample_to_s(8000) == 0.75
    assert TB.s_to_sample(0.0) == 2000
    assert TB.s_to_sample(-0.25) == 0
    assert TB.s_to_sample(1.0) == 10_000
    # Nearest sample: 0.00006 s is 0.48 of a sample after sample 2000, 0.00007 s 0.56.
    assert TB.s_to_sample(0.000_06) == 2000
    assert TB.s_to_sample(0.000_07) == 2001
    # Not clipped to the audio: before its first sample is a negative index.
    assert TB.s_to_sample(-0.5) == -2000
    assert TB.sample_to_ns(1) == 9_750_125_000
    # 1 / 22050 s = 45351.47 ns: sample times floor to whole ns (as the reader stamps them).
    tb = Timebase(start_ns=0, audio_start_ns=0, sample_rate=22050)
    assert tb.sample_to_ns(1) == 45_351
    assert tb.sample_to_ns(22050) == 1_000_000_000


def test_audio_seconds() -> None:
    assert TB.audio_s_to_s(0.4) == pytest.approx(0.15, abs=1e-15)
    assert TB.s_to_audio_s(0.15) == pytest.approx(0.4, abs=1e-15)
    assert TB.audio_s_to_ns(0.4) == 10_150_000_000
    assert TB.ns_to_audio_s(10_150_000_000) == pytest.approx(0.4, abs=1e-15)
    assert TB.segments_to_s([Segment(0.5, 1.0, True, "leaf")]) == (
        Segment(0.25, 0.75, True, "leaf"),)
    assert TB.segments_to_audio_s([Segment(0.25, 0.75, False, "ambient")]) == (
        Segment(0.5, 1.0, False, "ambient"),)


def test_scalars_give_python_numbers_arrays_give_arrays() -> None:
    assert type(TB.to_s(10_000_000_000)) is float and type(TB.to_ns(1.0)) is int
    assert type(TB.s_to_sample(1.0)) is int and type(TB.sample_to_ns(3)) is int
    got = TB.to_s([10_000_000_000, 9_750_000_000, 11_000_000_000])
    assert got.dtype == np.float64 and got.tolist() == [0.0, -0.25, 1.0]
    ns = TB.to_ns(np.array([0.0, 2.5, -0.25]))
    assert ns.dtype == np.int64 and ns.tolist() == [10_000_000_000, 12_500_000_000, 9_750_000_000]
    assert TB.sample_to_s(np.array([0, 2000, 8000])).tolist() == [-0.25, 0.0, 0.75]
    assert TB.s_to_sample([0.0, -0.25, 1.0]).tolist() == [2000, 0, 10_000]
    assert TB.sample_to_ns(np.array([0, 1, 8000])).tolist() == [9_750_000_000, 9_750_125_000,
                                                                10_750_000_000]
    assert TB.audio_s_to_ns([0.0, 0.4]).tolist() == [9_750_000_000, 10_150_000_000]
    assert TB.to_s(np.zeros(0, np.int64)).shape == (0,)


def test_samples_round_trip_through_seconds() -> None:
    tb = Timebase(start_ns=1_700_000_000_000_000_000, audio_start_ns=1_699_999_999_814_240_363,
                  sample_rate=22050)
    i = np.arange(-5, 22050 * 3600, 7919)  # an hour of audio
    np.testing.assert_array_equal(tb.s_to_sample(tb.sample_to_s(i)), i)
    t = tb.sample_to_ns(i)
    np.testing.assert_array_equal(tb.to_ns(tb.to_s(t)), t)


def test_no_audio() -> None:
    tb = Timebase(start_ns=5, audio_start_ns=5)
    assert not tb.has_audio and tb.audio_offset_s == 0.0 and tb.to_s(1_000_000_005) == 1.0
    with pytest.raises(StreamError, match="no audio"):
        tb.sample_to_s(0)
    with pytest.raises(StreamError, match="no audio"):
        tb.s_to_sample(0.0)
    with pytest.raises(StreamError):
        Timebase(0, 0, -1)


@pytest.mark.parametrize("first", ["audio", "wrench"])
def test_timebase_of_a_real_bag(make_bag: Callable[..., BagTruth], first: str) -> None:
    """A recorder's bag: 4096-sample buffers stamped at their end, no AudioInfo. With audio
    the first topic, its first sample lies one buffer (186 ms) before the bag's start."""
    truth = make_bag(samples_per_message=4096, audio_info=False, wrench=first == "wrench",
                     duration_s=3.0, contacts=(), width=32, height=24, embodiment="robot")
    data = read_bag(truth.path)
    tb = Timebase.of(data)
    assert (tb.start_ns, tb.audio_start_ns, tb.sample_rate) == (
        truth.start_ns, truth.audio_t0_ns, truth.sample_rate)
    assert tb.audio_offset_s == (truth.audio_t0_ns - truth.start_ns) / 1_000_000_000
    if first == "audio":
        assert tb.audio_offset_s == pytest.approx(-4096 / 22050, abs=1e-9)
    else:
        assert tb.audio_offset_s > 0
    # Sample times are the reader's own (first sample + i / rate).
    assert data.audio is not None
    i = np.arange(0, data.audio.n_samples, 1001)
    np.testing.assert_array_equal(tb.sample_to_ns(i), data.audio.times_ns()[i])

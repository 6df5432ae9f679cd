"""The analysis streams the compact audio: the same segmentation as on the whole float32
signal, in memory that does not grow with it."""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import segment_audio
from contact_viewer.session.analysis import Analysis, analyze, segment_signal
from contact_viewer.signals.spectrogram import mel_spectrogram
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import AudioStream
from contact_viewer.synthetic import BagTruth
from contact_viewer.synthetic.sounds import planted_signal

SR = 22050


def _s16_stream(seconds: float) -> AudioStream:
    """A synthetic leaf recording stored as a recorder's S16 samples."""
    y = planted_signal("leaf", ((0.3 * seconds, 0.5 * seconds), (0.7 * seconds, 0.8 * seconds)),
                       seconds, SR, rng=np.random.default_rng(7))
    ints = np.round(np.clip(y, -1.0, 32767 / 32768) * 32768).astype(np.int16)
    return AudioStream(stored=ints[:, None], full_scale=2.0**15, sample_rate=SR,
                       format="S16LE", t0_ns=0, topic="/audio")


def _analysis(audio: AudioStream) -> Analysis:
    return Analysis("leaf", "probe", audio, None, None, ())


def _peak_bytes(run: Callable[[], object]) -> int:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_streamed_segmentation_is_the_whole_array_one() -> None:
    audio = _s16_stream(40.0)
    params = SegmentationParams()
    whole = segment_audio(audio.mono, SR, params=params, label="leaf")
    streamed = segment_signal(_analysis(audio), params, "leaf")
    np.testing.assert_array_equal(streamed.envelope, whole.envelope)
    assert streamed.segments == whole.segments and len(whole.segments) >= 3
    assert (streamed.t_contact, streamed.t_non_contact, streamed.f_noise) == (
        whole.t_contact, whole.t_non_contact, whole.f_noise)


def test_segmenting_minutes_of_audio_holds_a_few_blocks_not_the_signal() -> None:
    """Not timed: tracemalloc's peak. Three minutes of S16 audio (7.9 MB stored, 16 MB as
    float32): the whole-array segmentation allocates several float64 copies of the signal;
    the streamed one a few blocks and the envelope (1/128 of the samples)."""
    audio = _s16_stream(180.0)
    params = SegmentationParams()
    float32_bytes = audio.n_samples * 4
    streamed = _peak_bytes(lambda: segment_signal(_analysis(audio), params, "leaf"))
    whole = _peak_bytes(lambda: segment_audio(audio.mono, SR, params=params, label="leaf"))
    assert whole > 4 * float32_bytes  # the bound below is one the old way breaks
    assert streamed < float32_bytes / 2, (streamed, float32_bytes)


def test_analysis_of_a_bag_reads_its_compact_audio(ros1_bag: BagTruth, tmp_path: Path
                                                   ) -> None:
    data = read_bag(ros1_bag.path)
    analysis = analyze(data, with_mel=True)
    assert data.audio is not None and analysis.audio is data.audio
    whole = segment_audio(data.audio.mono, data.audio.sample_rate, label=analysis.label)
    assert analysis.segmentation is not None
    np.testing.assert_array_equal(analysis.segmentation.envelope, whole.envelope)
    np.testing.assert_array_equal(analysis.mono, data.audio.mono)
    # The mel computed in the envelope's pass is the whole-array one.
    assert analysis.mel is not None
    np.testing.assert_array_equal(analysis.mel.db,
                                  mel_spectrogram(data.audio.mono, data.audio.sample_rate).db)
    assert analysis.mel_spectrogram() is analysis.mel


@pytest.mark.parametrize("block", [1000, 65536])
def test_analysed_blocks_cover_the_signal(ros1_bag: BagTruth, block: int) -> None:
    analysis = analyze(read_bag(ros1_bag.path))
    got = np.concatenate([b for _, b in analysis.analysed_blocks(block)])
    np.testing.assert_array_equal(got, analysis.analysed)

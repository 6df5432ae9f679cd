"""Diagnosing a reading from raw bytes: planted sounds coded every supported way, read back
wrong on purpose, and real bags without AudioInfo read with ``audio_format="auto"``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from format_bags import encode_pcm, write_format_bag

from contact_viewer.streams.audio import SAMPLE_FORMATS, SAMPLE_WIDTH, AudioFormat, decode_pcm
from contact_viewer.streams.diagnose import (
    FIT_TOLERANCE,
    Plausibility,
    Reading,
    clear_winner,
    plausibility,
    rank_readings,
)
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic.sounds import planted_signal


def _sound(rate: int, channels: int, *, seconds: float = 2.0, seed: int = 0) -> np.ndarray:
    """(n, channels) of the synthetic probe's noise with a twig contact, each channel its own."""
    return np.stack([planted_signal("twig", ((0.5, 1.2),), seconds, rate,
                                    rng=np.random.default_rng([seed, c]))
                     for c in range(channels)], axis=1)


def _bytes_per_s(reading: Reading, error: float = 0.0) -> float:
    return reading.bytes_per_s * (1.0 + error)


def _judge(raw: bytes, fmt: str, channels: int) -> Plausibility:
    return plausibility(decode_pcm(raw, AudioFormat(16000, channels, fmt)), sample_format=fmt)


@pytest.mark.parametrize("fmt", list(SAMPLE_FORMATS))
def test_every_coding_is_ranked_first_and_clearly(fmt: str) -> None:
    """Each coding, mono and stereo, at rates 44.1 kHz and 48 kHz apart: the true reading wins
    by the clear margin, with the messages' byte rate measured 1 % off."""
    for channels, rate in ((1, 48000), (2, 44100)):
        truth = Reading(fmt, rate, channels)
        raw = encode_pcm(_sound(rate, channels, seed=channels), fmt)[: 1 << 18]
        ranked = rank_readings(raw, bytes_per_s=_bytes_per_s(truth, 0.01))
        assert ranked[0].reading == truth, [str(r.reading) for r in ranked[:3]]
        assert clear_winner(ranked) == ranked[0]
        assert not ranked[0].plausibility.problem()
        # Every candidate fits the duration within the tolerance.
        assert all(1 / FIT_TOLERANCE <= (r.duration_ratio or 0) <= FIT_TOLERANCE
                   for r in ranked)


def test_float32_bytes_read_as_int16_are_bit_pattern_noise() -> None:
    raw = encode_pcm(_sound(44100, 2), "F32LE")
    right, wrong = _judge(raw, "F32LE", 2), _judge(raw, "S16LE", 2)
    # The low halves of the floats are a full-scale white channel: implausible, and costly.
    assert wrong.noise_channels > 0 and wrong.problem()
    assert not right.problem()
    assert wrong.cost > right.cost + 4


def test_int16_bytes_read_as_float32_are_nan_huge_or_denormal() -> None:
    raw = encode_pcm(_sound(22050, 1), "S16LE")
    judged = _judge(raw, "F32LE", 1)
    assert judged.valid < 0.9 and "NaN" in judged.problem()


def test_s8_read_as_u8_sits_at_full_scale() -> None:
    raw = encode_pcm(_sound(16000, 1), "S8")
    judged = _judge(raw, "U8", 1)
    assert judged.at_full_scale > 0.5 and "full scale" in judged.problem()


def test_channels_alike_where_they_should_be() -> None:
    """Interleaved stereo read as mono alternates between the channels (costly); mono read as
    stereo splits one signal into two (also costlier than the truth)."""
    stereo = encode_pcm(_sound(22050, 2), "S16LE")
    assert _judge(stereo, "S16LE", 1).cost > _judge(stereo, "S16LE", 2).cost + 0.2
    mono = encode_pcm(_sound(44100, 1), "S16LE")
    assert _judge(mono, "S16LE", 2).cost > _judge(mono, "S16LE", 1).cost


def test_rates_apart_only_by_the_duration_fit() -> None:
    """Readings differing only in rate decode the same samples: the byte rate separates them;
    without one they tie and no winner is clear."""
    truth = Reading("S16LE", 44100, 1)
    raw = encode_pcm(_sound(44100, 1), "S16LE")
    ranked = rank_readings(raw, bytes_per_s=_bytes_per_s(truth), formats=("S16LE",),
                           channels=(1,))
    assert [r.reading.sample_rate for r in ranked] == [44100, 48000]  # 32 kHz is 27 % off
    assert ranked[0].plausibility == ranked[1].plausibility
    assert clear_winner(ranked) == ranked[0]
    unknown = rank_readings(raw, bytes_per_s=None, formats=("S16LE",), channels=(1,))
    assert len({r.score for r in unknown}) == 1 and clear_winner(unknown) is None


def test_silence_has_no_clear_winner() -> None:
    ranked = rank_readings(bytes(1 << 14), bytes_per_s=88200)
    assert ranked and clear_winner(ranked) is None


def test_options_to_paste() -> None:
    assert Reading("F32LE", 44100, 2).options() == (
        "--audio-format F32LE --audio-rate 44100 --audio-channels 2")
    assert str(Reading("S24LE", 48000, 1)) == "S24LE, 48000 Hz, 1 ch"
    assert Reading("S24LE", 48000, 2).bytes_per_s == 3 * 2 * 48000


#: A representative subset: every coding once, channels and rates cycling.
SUBSET = [Reading(fmt, (16000, 22050, 44100, 48000)[i % 4], 1 + i % 2)
          for i, fmt in enumerate(SAMPLE_FORMATS)]


@pytest.mark.parametrize("truth", SUBSET, ids=str)
def test_auto_reads_real_bags_of_every_coding(truth: Reading, tmp_path: Path) -> None:
    """A bag without AudioInfo, read with ``audio_format="auto"``: the true reading, said so,
    the planted samples decoded (to the coding's precision) and nothing else asked for."""
    bag = write_format_bag(tmp_path / "probe_twig1.bag", truth, duration_s=4.0,
                           seed=SAMPLE_WIDTH[truth.sample_format])
    data = read_bag(bag.path, ReadOptions(audio_format="auto"))
    audio = data.audio
    assert audio is not None
    assert Reading(audio.format, audio.sample_rate, audio.channels) == truth, data.warnings
    assert audio.n_samples == bag.n_frames
    assert [w for w in data.warnings if "AudioInfo" in w] == [
        f"/audio: no AudioInfo; --audio-format auto read it as {truth.options()}"]
    assert not [w for w in data.warnings if "decoded audio lasts" in w]

"""Planted signals at a chosen level, and the demo's noise references with the config naming them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from contact_viewer.config import load_config
from contact_viewer.session.analysis import AnalysisSettings, analyze, embodiment_from_filename
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic.demo import DEMO_CONFIG, write_demo_bags
from contact_viewer.synthetic.sounds import CONTACT_RMS, background_noise, planted_signal


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x, np.float64) ** 2)))


def _band_db(x: np.ndarray, sr: float, lo: float, hi: float) -> float:
    spec = np.fft.rfft(np.asarray(x, np.float64))
    f = np.fft.rfftfreq(len(x), 1.0 / sr)
    return float(10 * np.log10(np.sum(np.abs(spec[(f >= lo) & (f < hi)]) ** 2) / len(x)))


def test_hum_gain_one_is_the_nominal_noise_and_a_gain_scales_only_the_hum() -> None:
    sr = 22050
    nominal = background_noise(sr, sr, embodiment="probe", rng=np.random.default_rng(3))
    same = background_noise(sr, sr, embodiment="probe", rng=np.random.default_rng(3),
                            hum_gain=1.0)
    np.testing.assert_array_equal(nominal, same)
    loud = background_noise(sr, sr, embodiment="probe", rng=np.random.default_rng(3),
                            hum_gain=10.0)
    # 20 dB more in the mains-hum band (50-250 Hz), the hiss above 1 kHz unchanged.
    assert _band_db(loud, sr, 40, 300) - _band_db(nominal, sr, 40, 300) == pytest.approx(20, abs=0.5)
    assert _band_db(loud, sr, 1000, 8000) == pytest.approx(_band_db(nominal, sr, 1000, 8000),
                                                           abs=0.01)


@pytest.mark.parametrize("snr_db", [8.0, 20.0])
def test_planted_contacts_sit_at_the_asked_level_above_the_noise(snr_db: float) -> None:
    sr, contacts = 22050, ((1.0, 3.0),)
    noise = planted_signal("leaf", (), 4.0, sr, rng=np.random.default_rng(0))
    y = planted_signal("leaf", contacts, 4.0, sr, rng=np.random.default_rng(0), snr_db=snr_db)
    assert y.shape == (4 * sr,)
    np.testing.assert_array_equal(y[: sr], noise[: sr])  # same noise before the contact
    contact = (y - noise)[int(1.5 * sr):int(2.5 * sr)]  # the sustained middle
    level = 20 * np.log10(_rms(contact) / _rms(noise))
    # The middle of a contact is at 0.75-1.0 of its full level, +-8 % wobble.
    assert snr_db - 3.5 <= level <= snr_db + 1.0, level
    assert np.all(y[3 * sr + 10:] == noise[3 * sr + 10:])
    nominal = planted_signal("leaf", contacts, 4.0, sr, rng=np.random.default_rng(0))
    assert _rms((nominal - noise)[int(1.5 * sr):int(2.5 * sr)]) == pytest.approx(
        CONTACT_RMS["leaf"], rel=0.3)


def test_demo_writes_each_embodiments_reference_and_a_config_using_them(tmp_path: Path) -> None:
    truths = write_demo_bags(tmp_path, probe=1, robot=1, width=32, height=24,
                             duration_s=8.0)
    config = load_config(tmp_path / DEMO_CONFIG)
    probe_ref, robot_ref = tmp_path / "humming.wav", tmp_path / "robo_humming.wav"
    assert config.noise_refs == {"probe": probe_ref.resolve(), "robot": robot_ref.resolve()}

    # Each reference is its embodiment's noise alone: the probe's 50 Hz mains hum, the
    # robot's 180 Hz motor whine.
    probe, probe_sr = sf.read(probe_ref)
    robot, robot_sr = sf.read(robot_ref)
    assert (probe_sr, robot_sr) == (22050, 44100)
    def line_db(x: np.ndarray, sr: float, f0: float) -> float:
        """Level of a line at f0 Hz above its neighbourhood (same width, just above it)."""
        return _band_db(x, sr, f0 - 5, f0 + 5) - _band_db(x, sr, f0 + 15, f0 + 25)

    assert line_db(probe, probe_sr, 50) > 10 and line_db(robot, robot_sr, 50) < 3
    assert line_db(robot, robot_sr, 180) > 10 and line_db(probe, probe_sr, 180) < 3

    # The robot bag, read as the demo reads it, is denoised against the robot's reference.
    robot_bag = next(t for t in truths if embodiment_from_filename(t.path) == "robot")
    data = read_bag(robot_bag.path,
                    ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE"))
    settings = AnalysisSettings(noise_ref=config.noise_refs["robot"])
    analysis = analyze(data, settings)
    assert analysis.denoise == "reference" and analysis.denoised is not None
    found = [(s.start_s, s.end_s) for s in analysis.segments if s.contact]
    assert len(found) == len(robot_bag.contacts_s)
    for (s, e), (ps, pe) in zip(found, robot_bag.contacts_s, strict=True):
        assert abs(s - ps) <= 0.05 and abs(e - pe) <= 0.05

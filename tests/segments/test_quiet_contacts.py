"""Quiet contacts are found and noise alone is not contact (the noise guard), on planted signals.

Every signal is steady background noise with contacts planted at known sample ranges
(:func:`contact_viewer.synthetic.sounds.planted_signal`); the checks compare the segmentation
with those planted times, never with what an earlier run computed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.segments.params import PRESETS, SegmentationParams
from contact_viewer.segments.segment import SegmentationResult, segment_audio
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.signals.denoise import spectral_gate
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagSpec, write_bag
from contact_viewer.synthetic.demo import write_noise_references
from contact_viewer.synthetic.sounds import background_noise, planted_signal

#: Boundaries must lie within this of the planted ones, seconds.
TOLERANCE_S = 0.150
TWO = ((3.0, 5.5), (9.0, 11.5))
FOUR = ((2.0, 4.0), (5.5, 7.5), (9.0, 10.8), (12.5, 14.0))
SEEDS = (0, 1, 2)
PROBE_SR, ROBOT_SR = 22050, 44100


def _contacts(result: SegmentationResult) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in result.segments if s.contact]


def _assert_planted(result: SegmentationResult, planted: tuple[tuple[float, float], ...]) -> None:
    found = _contacts(result)
    assert len(found) == len(planted), (found, planted, result.warnings)
    for (s, e), (ps, pe) in zip(found, planted, strict=True):
        assert abs(s - ps) <= TOLERANCE_S and abs(e - pe) <= TOLERANCE_S, (found, planted)


@pytest.mark.parametrize("preset", ["paper", "tree_classifier"])
@pytest.mark.parametrize(("label", "snr_db"), [("leaf", 8.0), ("twig", 9.0)])
@pytest.mark.parametrize("seed", SEEDS)
def test_contacts_8_to_9_db_above_the_floor_are_found(label: str, snr_db: float, seed: int,
                                                      preset: str) -> None:
    y = planted_signal(label, TWO, 15.0, PROBE_SR, rng=np.random.default_rng(seed),
                       snr_db=snr_db)
    result = segment_audio(y, PROBE_SR, params=PRESETS[preset], label=label)
    # The fixed guard this replaces (F_signal >= 3 F_noise) would have dropped them all.
    assert result.contrast < 3.0
    _assert_planted(result, TWO)
    assert {s.label for s in result.segments if s.contact} == {label}


@pytest.mark.parametrize("seed", SEEDS)
def test_robot_hum_with_envelope_contrast_about_2_7_keeps_every_contact(seed: int) -> None:
    # The robot's motor whine five times louder than nominal: a steady, loud floor.
    y = planted_signal("trunk", FOUR, 15.5, ROBOT_SR, rng=np.random.default_rng(seed),
                       embodiment="robot", hum_gain=5.0, snr_db=8.5)
    result = segment_audio(y, ROBOT_SR, params=PRESETS["paper"], label="trunk")
    assert 2.5 <= result.contrast <= 2.9, result.contrast
    _assert_planted(result, FOUR)


AMBIENT_CASES: dict[str, dict[str, Any]] = {
    "probe": {"embodiment": "probe", "sr": PROBE_SR},
    "probe_loud_hum": {"embodiment": "probe", "sr": PROBE_SR, "hum_gain": 10.0},
    "robot": {"embodiment": "robot", "sr": ROBOT_SR},
    "robot_loud_hum": {"embodiment": "robot", "sr": ROBOT_SR, "hum_gain": 5.0},
}


@pytest.mark.parametrize("preset", ["paper", "tree_classifier"])
@pytest.mark.parametrize("case", list(AMBIENT_CASES))
@pytest.mark.parametrize("denoised", [False, True], ids=["raw", "denoised"])
def test_ambient_noise_alone_has_no_contact(case: str, preset: str, denoised: bool) -> None:
    spec = AMBIENT_CASES[case]
    sr = spec["sr"]
    y = planted_signal("leaf", (), 30.0, sr, rng=np.random.default_rng(11),
                       embodiment=spec["embodiment"], hum_gain=spec.get("hum_gain", 1.0))
    if denoised:  # what is left after gating is sparse bursts, not a steady floor
        ref = background_noise(5 * sr, sr, embodiment=spec["embodiment"],
                               rng=np.random.default_rng(12), hum_gain=spec.get("hum_gain", 1.0))
        y = spectral_gate(y, sr, ref)
    result = segment_audio(y, sr, params=PRESETS[preset], label="leaf")
    assert _contacts(result) == []
    assert not result.contrast_ok
    assert any("never stands out of its noise floor" in w for w in result.warnings)
    # The paper's relative threshold alone would have found "contact" here.
    assert result.t_contact_paper < result.t_noise


def test_the_guard_is_what_rejects_noise_and_its_level_is_a_parameter() -> None:
    y = planted_signal("leaf", TWO, 15.0, PROBE_SR, rng=np.random.default_rng(0), snr_db=8.0)
    noise = planted_signal("leaf", (), 15.0, PROBE_SR, rng=np.random.default_rng(0))
    # Without the guard (noise_k = 0) the paper's equations "find" contact in noise alone.
    off = PRESETS["tree_classifier"].replace(noise_k=0.0)
    assert _contacts(segment_audio(noise, PROBE_SR, params=off, label="leaf"))
    # A guard 12 dB above the floor's median, above the contacts' own level (an 8 dB contact
    # lifts the envelope 20 log10(sqrt(1 + 10^0.8)) = 8.6 dB), rejects them.
    result = segment_audio(y, PROBE_SR, label="leaf")
    assert 20 * np.log10(result.t_noise / result.noise_median) == pytest.approx(
        5.0 * result.noise_std_db)
    strict = segment_audio(y, PROBE_SR, params=SegmentationParams(
        noise_k=12.0 / result.noise_std_db), label="leaf")
    assert _contacts(strict) == [] and not strict.contrast_ok
    # The fixed contrast guard is still there for whoever sets it.
    fixed = segment_audio(y, PROBE_SR, params=SegmentationParams(min_contrast=3.0), label="leaf")
    assert _contacts(fixed) == [] and any("min_contrast = 3" in w for w in fixed.warnings)


def test_t_non_contact_below_the_noise_floor_is_a_warning_naming_the_fixes(
        tmp_path: Path) -> None:
    truth = write_bag(tmp_path / "probe_leaf1.bag",
                      BagSpec(label="leaf", duration_s=15.0, width=160, height=120,
                              image_encoding=None))
    data = read_bag(truth.path)
    tree = PRESETS["tree_classifier"]
    raw = analyze(data, AnalysisSettings(params=tree, preset="tree_classifier"))
    assert raw.segmentation is not None
    assert raw.segmentation.t_non_contact < raw.segmentation.f_noise
    warning = [w for w in raw.warnings if "below the noise floor" in w]
    assert len(warning) == 1 and str(truth.path) in warning[0]
    assert "--noise-ref" in warning[0] and "larger beta_factor" in warning[0]
    # The warning's beta_factor is enough: T_non-contact then lies above the noise floor
    # and the quiet stretches between the planted contacts become ambient.
    beta = float(warning[0].split("larger beta_factor (about ")[1].split(")")[0])
    fixed = analyze(data, AnalysisSettings(params=tree.replace(beta_factor=beta)))
    assert not any("below the noise floor" in w for w in fixed.warnings)
    assert [s for s in fixed.segments if not s.contact]

    # Denoising against the probe's reference is the other fix.
    probe_ref = write_noise_references(tmp_path / "refs")[0]
    gated = analyze(data, AnalysisSettings(params=tree, noise_ref=probe_ref))
    assert gated.denoise == "reference"
    assert not any("below the noise floor" in w for w in gated.warnings), gated.warnings
    ambient = [s for s in gated.segments if not s.contact]
    assert ambient, "no ambient interval after denoising"
    (_, c1e), (c2s, _) = truth.contacts_s
    assert any(s.start_s < c2s and s.end_s > c1e for s in ambient)

    # The paper's beta_factor 0.5 on the same bag needs no warning.
    assert not any("below the noise floor" in w for w in analyze(data).warnings)

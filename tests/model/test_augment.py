"""The paper's training augmentation (``model.augment``) on planted signals, and how
training uses it: copies of training windows only, seeded, recorded, cached by identity;
Ctrl-C during the epochs keeps the best epoch so far."""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile as sf

from contact_viewer.errors import ConfigError, ParameterError
from contact_viewer.model.augment import (
    AugmentSettings,
    augment_bag,
    augment_copies,
    check_noise_files,
    cut_window,
    phase_vocoder,
    rng_for,
    rotate_frame,
)
from contact_viewer.segments.windows import Window, plan_windows

SR = 16000
#: Every draw off: a copy is the windows as they are.
OFF = AugmentSettings(copies=1, pitch_semitones=0.0, stretch=0.0, gain_db=0.0, polarity_p=0.0,
                      clip_p=0.0, noise_snr_db=(), motor_p=0.0, rotate_deg=0.0)


def tone(freq_hz: float, seconds: float = 3.0, amp: float = 0.3) -> np.ndarray:
    t = np.arange(round(seconds * SR)) / SR
    return (amp * np.sin(2 * np.pi * freq_hz * t)).astype(np.float32)


def peak_hz(y: np.ndarray) -> float:
    spectrum = np.abs(np.fft.rfft(y * np.hanning(len(y)), n=8 * len(y)))
    return float(np.argmax(spectrum) * SR / (8 * len(y)))


def band_rms(y: np.ndarray, lo: float, hi: float) -> float:
    spec = np.fft.rfft(y)
    f = np.fft.rfftfreq(len(y), 1 / SR)
    spec[(f < lo) | (f > hi)] = 0
    return float(np.sqrt(np.mean(np.fft.irfft(spec, n=len(y)) ** 2)))


def window(start_s: float, length_s: float = 0.8, truth: str | None = "leaf") -> Window:
    return Window(index=0, start_s=start_s, end_s=start_s + length_s,
                  center_s=start_s + length_s / 2, truth=truth, segment=0)


@pytest.mark.parametrize("semitones", [-2.0, 0.0, 1.0, 2.0])
@pytest.mark.parametrize("rate", [0.9, 1.0, 1.1])
def test_frequency_scaling_moves_a_planted_tone_and_keeps_the_window_length(
        semitones: float, rate: float) -> None:
    clip = cut_window(tone(1000.0), SR, window(1.0), 2 ** (semitones / 12), rate)
    assert len(clip) == round(0.8 * SR)
    expected = 1000.0 * 2 ** (semitones / 12)
    assert peak_hz(clip) == pytest.approx(expected, rel=0.005), "pitch x factor, stretch none"
    assert np.sqrt(np.mean(clip**2)) == pytest.approx(0.3 / np.sqrt(2), rel=0.12)


@pytest.mark.parametrize("rate", [0.8, 1.25])
def test_time_stretch_keeps_pitch_and_level_like_librosa(rate: float) -> None:
    import librosa

    y = tone(1234.5, 2.0)
    ours = phase_vocoder(y, rate)
    ref = librosa.effects.time_stretch(y, rate=rate, n_fft=512, hop_length=128)
    assert len(ours) == pytest.approx(len(y) / rate, abs=256)
    assert peak_hz(ours) == pytest.approx(1234.5, rel=0.003)
    mid = slice(2000, -2000)
    assert np.sqrt(np.mean(ours[mid] ** 2)) == pytest.approx(np.sqrt(np.mean(ref[mid] ** 2)),
                                                             rel=0.02)


def test_all_draws_off_gives_the_windows_back_end_to_end() -> None:
    y = np.random.default_rng(0).normal(0, 0.1, 3 * SR).astype(np.float32)
    wins = [window(0.4, truth="leaf"), window(1.2, truth="ambient")]
    copy = augment_bag(y, SR, wins, OFF, np.random.default_rng(1))
    n = round(0.8 * SR)
    np.testing.assert_array_equal(copy.audio[:n], y[round(0.4 * SR):round(0.4 * SR) + n])
    np.testing.assert_array_equal(copy.audio[n:], y[round(1.2 * SR):round(1.2 * SR) + n])
    assert [(w.start_s, w.end_s, w.truth) for w in copy.windows] == [
        (0.0, pytest.approx(0.8), "leaf"), (pytest.approx(0.8), pytest.approx(1.6), "ambient")]
    assert [w.sample_range(SR) for w in copy.windows] == [(0, n), (n, 2 * n)]


def test_polarity_gain_and_clipping() -> None:
    y = tone(500.0)
    wins = [window(1.0)]
    flipped = augment_bag(y, SR, wins, replace(OFF, polarity_p=1.0), np.random.default_rng(0))
    lo = round(1.0 * SR)
    np.testing.assert_allclose(flipped.audio, -y[lo:lo + len(flipped.audio)], atol=1e-7)
    for seed in range(5):
        loud = augment_bag(y, SR, wins, replace(OFF, gain_db=6.0), np.random.default_rng(seed))
        ratio_db = 20 * np.log10(np.max(np.abs(loud.audio)) / 0.3)
        assert -6.01 <= ratio_db <= 6.01
        assert loud.draws["gain_db"] == pytest.approx(ratio_db, abs=0.01)
    clipped = augment_bag(y, SR, wins, replace(OFF, clip_p=1.0), np.random.default_rng(0))
    peak = np.max(np.abs(clipped.audio))
    assert 0.3 * 0.3 - 1e-6 <= peak <= 0.8 * 0.3 + 1e-6
    assert np.mean(np.isclose(np.abs(clipped.audio), peak)) > 0.1, "flat tops"


@pytest.mark.parametrize("snr_db", [30.0, 20.0, 10.0])
def test_added_noise_is_at_the_planted_level_below_the_bag(snr_db: float) -> None:
    y = tone(800.0, 4.0)
    wins = [window(0.5), window(1.5), window(2.5)]
    hits = 0
    for seed in range(12):
        copy = augment_bag(y, SR, wins, replace(OFF, noise_snr_db=(snr_db,)),
                           np.random.default_rng(seed))
        clean = np.concatenate([y[round(w.start_s * SR):round(w.start_s * SR) + round(0.8 * SR)]
                                for w in wins])
        residual = copy.audio - clean
        if "noise_snr_db" not in copy.draws:
            np.testing.assert_array_equal(residual, 0.0)
            continue
        hits += 1
        level = 20 * np.log10(np.sqrt(np.mean(residual**2)) / np.sqrt(np.mean(y**2)))
        assert level == pytest.approx(-snr_db, abs=0.3)
    assert 2 <= hits <= 11, "one level or none, each about equally likely"


def test_motor_noise_from_a_recording_goes_into_the_copy_and_its_noise_reference() -> None:
    contact = tone(700.0, 3.0, amp=0.05)
    motor = tone(3000.0, 1.3, amp=0.2)  # a steady whine the probe recordings do not have
    ref = np.random.default_rng(0).normal(0, 0.001, SR).astype(np.float32)
    settings = replace(OFF, motor_p=1.0, motor_gain_db=(0.0, 0.0))
    copy = augment_bag(contact, SR, [window(0.5), window(1.5)], settings,
                       np.random.default_rng(3), noises=[motor], noise_ref=ref)
    whine = 0.2 / np.sqrt(2)
    assert band_rms(copy.audio, 2900, 3100) == pytest.approx(whine, rel=0.1)
    assert band_rms(copy.audio, 600, 800) == pytest.approx(0.05 / np.sqrt(2), rel=0.1)
    assert copy.noise_ref is not None and len(copy.noise_ref) == len(ref)
    assert band_rms(copy.noise_ref, 2900, 3100) == pytest.approx(whine, rel=0.1)
    assert copy.draws["motor"] == 0
    without = augment_bag(contact, SR, [window(0.5)], replace(settings, motor_p=0.0),
                          np.random.default_rng(3), noises=[motor], noise_ref=ref)
    assert band_rms(without.audio, 2900, 3100) < 1e-3
    np.testing.assert_array_equal(without.noise_ref, ref)


def test_rotation_turns_a_planted_dot_counter_clockwise() -> None:
    frame = np.zeros((41, 41, 3), np.uint8)
    frame[20, 30] = 255  # right of the centre (20, 20)
    turned = rotate_frame(frame, 90.0)
    assert turned.shape == frame.shape and turned.dtype == np.uint8
    assert [tuple(p) for p in np.argwhere(turned[..., 0] == turned[..., 0].max())] == [(10, 20)]
    copy = augment_bag(tone(500.0), SR, [window(1.0)], replace(OFF, rotate_deg=30.0),
                       np.random.default_rng(0), frame_at=lambda t: frame if t == 1.4 else None)
    assert copy.frame_at is not None
    moved = copy.frame_at(copy.windows[0].center_s)
    assert moved is not None and not np.array_equal(moved, frame), "the window's own frame"


def test_copies_are_seeded_per_bag_and_skip_unlabelled_windows() -> None:
    y = np.random.default_rng(5).normal(0, 0.05, 4 * SR).astype(np.float32)
    wins = [window(0.4), window(1.2, truth=None), window(2.0, truth="ambient"),
            window(2.8, truth="marble")]
    settings = AugmentSettings(copies=2)
    first = augment_copies("a.bag", y, SR, wins, settings, 7, classes=("leaf", "ambient"))
    again = augment_copies("a.bag", y, SR, wins, settings, 7, classes=("leaf", "ambient"))
    assert [i for i, _ in first] == ["a.bag#aug1", "a.bag#aug2"]
    for (_, a), (_, b) in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.audio, b.audio)
        assert [w.truth for w in a.windows] == ["leaf", "ambient"]
    assert not np.array_equal(first[0][1].audio, first[1][1].audio), "copies differ"
    other = augment_copies("a.bag", y, SR, wins, settings, 8, classes=("leaf", "ambient"))
    assert not np.array_equal(first[0][1].audio, other[0][1].audio), "the seed matters"
    assert rng_for(7, 1, "a.bag").random() != rng_for(7, 1, "b.bag").random()
    assert augment_copies("a.bag", y, SR, [window(1.2, truth=None)], settings, 7,
                          classes=("leaf",)) == []


def test_settings_refuse_out_of_range_values_and_bad_noise_files(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="copies=0"):
        AugmentSettings(copies=0)
    with pytest.raises(ParameterError, match=r"stretch=0\.6"):
        AugmentSettings(stretch=0.6)
    with pytest.raises(ParameterError, match="motor_gain_db"):
        AugmentSettings(motor_gain_db=(3.0, -3.0))
    text = tmp_path / "motor.wav"
    text.write_text("not audio")
    with pytest.raises(ConfigError, match="augmentation noise cannot be read") as err:
        check_noise_files([text])
    assert str(text) in str(err.value)
    with pytest.raises(ConfigError, match=str(tmp_path / "missing.wav")):
        check_noise_files([tmp_path / "missing.wav"])


# -- training -------------------------------------------------------------------------------


def _examples(synth_audio: Callable[..., Any], sr: int = 16000) -> list[tuple[Any, ...]]:
    out = []
    for i, label in enumerate(("leaf", "twig", "trunk") * 2):
        s = synth_audio(label, "probe", sr, seed=40 + i, duration_s=6.0)
        wins = plan_windows(s.duration_s, s.segments)
        out.append((f"probe_{label}{i}", s.audio, sr, wins, None, s.noise_ref))
    return out


def _labelled(bags: list[tuple[Any, ...]], ids: list[str]) -> int:
    return sum(sum(w.truth is not None for w in b[3]) for b in bags if b[0] in ids)


def test_training_adds_copies_of_training_windows_only(
        tmp_path: Path, synth_audio: Callable[..., Any]) -> None:
    from contact_viewer.model import train_model

    bags = _examples(synth_audio)
    motor = tmp_path / "robo_humming.wav"
    sf.write(motor, tone(3000.0, 2.0, amp=0.02), SR)
    plain = train_model("features", bags, out_dir=tmp_path / "plain", val_fraction=0.34,
                        epochs=3, seed=0)
    aug = train_model("features", bags, out_dir=tmp_path / "aug", val_fraction=0.34,
                      epochs=3, seed=0, augment=AugmentSettings(copies=2, noise=(motor,)))
    assert aug.train_bags == plain.train_bags and aug.val_bags == plain.val_bags
    n_train = _labelled(bags, plain.train_bags)
    assert plain.metrics["train"].n == n_train
    assert aug.metrics["train"].n == 3 * n_train, "originals + 2 copies each"
    assert aug.metrics["val"].n == plain.metrics["val"].n == _labelled(bags, plain.val_bags)


def test_ctrl_c_during_the_epochs_keeps_the_best_epoch_so_far(
        tmp_path: Path, synth_audio: Callable[..., Any]) -> None:
    from contact_viewer.model import load_model, train_model

    seen: list[dict[str, float]] = []

    def stop_at_4(entry: dict[str, float]) -> None:
        seen.append(dict(entry))
        if entry["epoch"] == 4:
            raise KeyboardInterrupt

    result = train_model("features", _examples(synth_audio), out_dir=tmp_path / "m",
                         val_fraction=0.34, epochs=50, seed=0, on_epoch=stop_at_4)
    assert result.interrupted
    assert [e["epoch"] for e in seen] == [1, 2, 3, 4]
    assert all({"train_loss", "val_loss", "val_macro_f1"} <= set(e) for e in seen)
    assert len(result.history) == 4 and 1 <= result.best_epoch <= 4
    best = max(seen, key=lambda e: (e["val_macro_f1"], -e["val_loss"]))
    assert result.best_epoch == best["epoch"]
    model = load_model(tmp_path / "m")  # a complete model directory
    assert model.config.kind == "features"


def test_fusion_embeds_augmented_windows_once_under_their_identity(
        tmp_path: Path, tiny_encoders: Any, synth_audio: Callable[..., Any]) -> None:
    from contact_viewer.model import ModelCache, train_model
    from contact_viewer.model.config import EncoderRefs, FusionSettings, ModelConfig

    bags = []
    for i, label in enumerate(("leaf", "twig")):
        s = synth_audio(label, "probe", 16000, seed=60 + i, duration_s=2.4)
        bags.append((f"bag{i}", s.audio, s.sr, plan_windows(s.duration_s, s.segments)))
    cfg = ModelConfig(kind="fusion",
                      encoders=EncoderRefs(ast=str(tiny_encoders.ast), clap=str(tiny_encoders.clap)),
                      fusion=FusionSettings(d_model=16, n_heads=2, ff_dim=32, n_layers=1))
    keys = {b[0]: {"bag": {"name": b[0]}} for b in bags}
    cache = ModelCache(tmp_path / "cache")

    def entries() -> set[Path]:
        return set((tmp_path / "cache").rglob("*.safetensors"))

    def run(seed: int) -> None:
        train_model("fusion", bags, out_dir=tmp_path / f"m{seed}", val_fraction=0.0, epochs=1,
                    config=cfg, cache=cache, cache_keys=keys,
                    augment=AugmentSettings(copies=2), augment_seed=seed)

    run(0)
    first = entries()
    assert len(first) == 2 * 3, "each bag and its two copies, once"
    run(0)
    assert entries() == first, "the same copies are read back, not embedded again"
    run(1)
    assert len(entries() - first) == 2 * 2, "another seed: new copies; originals shared"


def test_digests_in_the_record_are_the_files_bytes(tmp_path: Path) -> None:
    wav = tmp_path / "m.wav"
    sf.write(wav, tone(100.0, 0.5), SR)
    noise = AugmentSettings(noise=(wav,)).to_dict()["noise"]
    assert noise == [{"path": str(wav),
                      "blake2b": hashlib.blake2b(wav.read_bytes(), digest_size=16).hexdigest()}]
    gone = tmp_path / "gone.wav"
    with pytest.raises(ConfigError, match="augmentation noise cannot be read") as err:
        AugmentSettings(noise=(gone,)).to_dict()
    assert err.value.path == gone

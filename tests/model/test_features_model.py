"""The features kind: floor-normalised features, probe -> robot transfer, save / load."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contact_viewer.errors import ModelError
from contact_viewer.model import (
    BagExamples,
    FeatureSettings,
    ModelConfig,
    classification_metrics,
    load_model,
    predict_windows,
    train_model,
)
from contact_viewer.model.features import feature_names, window_features
from contact_viewer.segments.windows import plan_windows

CONTACT = ("leaf", "twig", "trunk")


@pytest.fixture(scope="module")
def probe_model(tmp_path_factory: pytest.TempPathFactory,
                synth_audio: Callable[..., object]) -> tuple[Path, object]:
    """A features model trained on 9 probe-like bags (6 s, 22.05 kHz, probe noise)."""
    bags = []
    for i in range(9):
        s = synth_audio(CONTACT[i % 3], "probe", 22050, i, duration_s=6.0)
        bags.append(BagExamples(f"probe{i}", s.audio, s.sr,
                                plan_windows(s.duration_s, s.segments), None, s.noise_ref))
    out = tmp_path_factory.mktemp("features_model")
    result = train_model("features", bags, out_dir=out, seed=0, epochs=100)
    return out, result


def test_feature_matrix_shape_and_names(synth_audio: Callable[..., object]) -> None:
    s = synth_audio("leaf", "probe", 22050, 0)
    cfg = ModelConfig()
    wins = plan_windows(s.duration_s, s.segments)
    f = window_features(s.audio, s.sr, wins, config=cfg)
    assert f.shape == (len(wins), len(feature_names(cfg)))
    assert f.dtype == np.float32 and np.isfinite(f).all()
    assert window_features(s.audio, s.sr, [], config=cfg).shape == (0, f.shape[1])


def test_ambient_sits_at_the_floor_for_both_embodiments(synth_audio: Callable[..., object]
                                                        ) -> None:
    """Without contact, level ~0 dB above the floor whatever the noise (probe or robot)."""
    cfg = ModelConfig()
    rms = feature_names(cfg).index("rms_db_mean")
    for embodiment, sr in (("probe", 22050), ("robot", 44100)):
        s = synth_audio("trunk", embodiment, sr, 3)
        wins = plan_windows(s.duration_s, s.segments, rule="inside")
        for ref in (None, s.noise_ref):
            f = window_features(s.audio, s.sr, wins, config=cfg, noise_ref=ref)
            amb = [k for k, w in enumerate(wins) if w.truth == "ambient"]
            con = [k for k, w in enumerate(wins) if w.truth == "trunk"]
            assert np.abs(f[amb, rms]).max() < 3.0, embodiment
            assert f[con, rms].min() > 10.0, embodiment


def test_probe_to_robot_transfer(probe_model: tuple[Path, object],
                                 synth_audio: Callable[..., object]) -> None:
    """Trained on probe-like bags, evaluated on robot-like ones (other noise, 44.1 kHz)."""
    out, _ = probe_model
    model = load_model(out, classes=("leaf", "twig", "trunk", "ambient"), window_s=0.8)
    truth: list[str | None] = []
    pred: list[str] = []
    gains = np.random.default_rng(7).uniform(0.5, 1.5, size=9)
    for i in range(9):
        s = synth_audio(CONTACT[i % 3], "robot", 44100, 100 + i, gain=float(gains[i]))
        wins = plan_windows(s.duration_s, s.segments)
        p = predict_windows(model, s.audio, s.sr, wins, noise_ref=s.noise_ref)
        assert p.probabilities.shape == (len(wins), 4)
        np.testing.assert_allclose(p.probabilities.sum(axis=1), 1.0, atol=1e-5)
        truth += [w.truth for w in wins]
        pred += p.labels
    m = classification_metrics(truth, pred)
    print(f"\nprobe->robot macro F1 {m.macro_f1:.3f}, binary F1 {m.binary.f1:.3f}, "
          f"n={m.n} (+{m.n_unlabeled} unlabeled)\n{m.confusion}")
    assert m.macro_f1 >= 0.8
    assert m.binary.f1 >= 0.85


def test_split_is_by_bag_and_metrics_saved(probe_model: tuple[Path, object]) -> None:
    out, result = probe_model
    assert set(result.train_bags).isdisjoint(result.val_bags)  # type: ignore[attr-defined]
    assert len(result.val_bags) == 3  # one per contact class  # type: ignore[attr-defined]
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["val_bags"] == result.val_bags  # type: ignore[attr-defined]
    assert "macro_f1" in saved["metrics"]["val"]


def test_save_load_round_trip_identical(probe_model: tuple[Path, object],
                                        synth_audio: Callable[..., object]) -> None:
    out, _ = probe_model
    s = synth_audio("twig", "robot", 44100, 55)
    wins = plan_windows(s.duration_s, s.segments)
    a = predict_windows(load_model(out), s.audio, s.sr, wins)
    b = predict_windows(load_model(out), s.audio, s.sr, wins)
    np.testing.assert_array_equal(a.probabilities, b.probabilities)
    assert load_model(out).model_id == load_model(out).model_id


def test_numpy_forward_matches_torch(probe_model: tuple[Path, object]) -> None:
    import torch
    from safetensors.torch import load_file

    from contact_viewer.model.heads import MLPHead

    out, _ = probe_model
    model = load_model(out)
    cfg = model.config
    n_in = len(feature_names(cfg))
    head = MLPHead(n_in, cfg.hidden, len(cfg.classes), cfg.dropout)
    state = load_file(str(out / "model.safetensors"))
    head.load_state_dict({k: v for k, v in state.items() if k.startswith("linears.")})
    head.eval()
    x = np.random.default_rng(0).standard_normal((5, n_in)).astype(np.float32)
    feats = x * model.std + model.mean  # type: ignore[attr-defined]
    with torch.no_grad():
        expected = torch.softmax(head(torch.from_numpy(x)), dim=1).numpy()
    np.testing.assert_allclose(model.classify({"features": feats}), expected, atol=1e-5)


def test_training_is_deterministic(tmp_path: Path, synth_audio: Callable[..., object]) -> None:
    bags = []
    for i in range(4):
        s = synth_audio(CONTACT[i % 2], "probe", 16000, 40 + i, duration_s=4.0)
        bags.append((f"b{i}", s.audio, s.sr, plan_windows(s.duration_s, s.segments), None, None))
    a = train_model("features", bags, out_dir=tmp_path / "a", seed=3, epochs=5)
    b = train_model("features", bags, out_dir=tmp_path / "b", seed=3, epochs=5)
    assert a.history == b.history
    assert (tmp_path / "a" / "model.safetensors").read_bytes() == \
        (tmp_path / "b" / "model.safetensors").read_bytes()


def test_image_stats_need_frames(tmp_path: Path, synth_audio: Callable[..., object],
                                 frames: Callable[..., Callable[[float], np.ndarray]]) -> None:
    s = synth_audio("leaf", "probe", 16000, 9, duration_s=4.0)
    wins = plan_windows(s.duration_s, s.segments)
    cfg = ModelConfig(features=FeatureSettings(image_stats=True))
    f = window_features(s.audio, s.sr, wins, config=cfg, frame_at=frames(0))
    assert f.shape[1] == len(feature_names(cfg)) == len(feature_names(ModelConfig())) + 4
    with pytest.raises(ModelError, match="camera"):
        window_features(s.audio, s.sr, wins, config=cfg)
    train_model("features", [("b", s.audio, s.sr, wins, frames(0), None)], out_dir=tmp_path,
                config=cfg, epochs=2, val_fraction=0.0)
    with pytest.raises(ModelError, match="camera"):
        predict_windows(load_model(tmp_path), s.audio, s.sr, wins)

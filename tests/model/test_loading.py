"""Model directories: config validation and clear errors before any work."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contact_viewer.errors import ModelError
from contact_viewer.model import (
    EncoderRefs,
    ModelConfig,
    load_model,
    predict_windows,
    train_model,
)
from contact_viewer.segments.windows import plan_windows


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory,
              synth_audio: Callable[..., object]) -> Path:
    s = synth_audio("leaf", "probe", 16000, 1, duration_s=4.0)
    out = tmp_path_factory.mktemp("m")
    train_model("features", [("a", s.audio, s.sr, plan_windows(s.duration_s, s.segments))],
                out_dir=out, epochs=2, val_fraction=0.0)
    return out


def copy_model(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def test_config_round_trip(tmp_path: Path) -> None:
    cfg = ModelConfig(kind="fusion", window_s=0.5, encoders=EncoderRefs(ast="encoders/ast"))
    cfg.save(tmp_path)
    back = ModelConfig.load(tmp_path)
    assert back == cfg
    assert back.resolve_encoder("ast", tmp_path) == tmp_path / "encoders" / "ast"
    assert back.resolve_encoder("vit", tmp_path) is None


def test_config_is_frozen_and_changed_by_copies(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                ) -> None:
    cfg = ModelConfig(kind="fusion", encoders=EncoderRefs(ast="encoders/ast"))
    for target, name in ((cfg, "window_s"), (cfg.fusion, "d_model"), (cfg.encoders, "ast"),
                         (cfg.features, "n_fft")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(target, name, 1)
    monkeypatch.chdir(tmp_path)
    absolute = cfg.with_absolute_encoders()
    assert absolute.encoders.ast == str(tmp_path.resolve() / "encoders" / "ast")
    assert cfg.encoders.ast == "encoders/ast", "the original is unchanged"
    assert (absolute.encoders.clap, absolute.encoders.vit) == (None, None)
    both = cfg.encoders.with_refs({"clap": "/c", "ast": None})
    assert (both.ast, both.clap, both.vit) == (None, "/c", None)
    with pytest.raises(ModelError, match="unknown encoder name"):
        cfg.encoders.with_refs({"vit2": "/v"})


def test_missing_directory(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="not found") as err:
        load_model(tmp_path / "nope")
    assert err.value.path == tmp_path / "nope"


def test_a_file_is_not_a_model(tmp_path: Path) -> None:
    (tmp_path / "x.safetensors").write_bytes(b"")
    with pytest.raises(ModelError, match="not a model directory"):
        load_model(tmp_path / "x.safetensors")


@pytest.mark.parametrize("missing", ["config.json", "model.safetensors"])
def test_incomplete_directory(model_dir: Path, tmp_path: Path, missing: str) -> None:
    d = copy_model(model_dir, tmp_path / "m")
    (d / missing).unlink()
    with pytest.raises(ModelError, match=f"incomplete: {missing}"):
        load_model(d)


def test_other_classes(model_dir: Path) -> None:
    with pytest.raises(ModelError, match="classes"):
        load_model(model_dir, classes=("leaf", "twig", "trunk", "ambient", "fruit"))
    with pytest.raises(ModelError, match="classes"):
        load_model(model_dir, classes=("twig", "leaf", "trunk", "ambient"))  # order matters


def test_other_window_length(model_dir: Path, synth_audio: Callable[..., object]) -> None:
    with pytest.raises(ModelError, match=r"0\.8 s windows, not the 0\.5 s"):
        load_model(model_dir, window_s=0.5)
    model = load_model(model_dir, window_s=0.8)
    s = synth_audio("leaf", "probe", 16000, 2, duration_s=3.0)
    with pytest.raises(ModelError, match=r"0\.8 s windows"):
        predict_windows(model, s.audio, s.sr, plan_windows(3.0, [], window_s=0.5))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: "{not json", "not valid JSON"),
    (lambda d: {**d, "kind": "cnn"}, "kind='cnn'"),
    (lambda d: {**d, "windw_s": 1}, "unknown key"),
    (lambda d: {**d, "window_s": "0.8"}, "invalid model config"),
    (lambda d: {**d, "features": {**d["features"], "n_fft": 1000}}, "power of two"),
    (lambda d: {**d, "format_version": 99}, "newer"),
])
def test_invalid_config_names_file_and_problem(model_dir: Path, tmp_path: Path,
                                               edit: Callable[[dict], object],
                                               message: str) -> None:
    d = copy_model(model_dir, tmp_path / "m")
    data = json.loads((d / "config.json").read_text())
    new = edit(data)
    (d / "config.json").write_text(new if isinstance(new, str) else json.dumps(new))
    with pytest.raises(ModelError, match=message) as err:
        load_model(d)
    assert "config.json" in str(err.value)


def test_corrupt_or_mismatched_weights(model_dir: Path, tmp_path: Path) -> None:
    d = copy_model(model_dir, tmp_path / "m")
    (d / "model.safetensors").write_bytes(b"garbage")
    with pytest.raises(ModelError, match="cannot be read"):
        load_model(d)
    d2 = copy_model(model_dir, tmp_path / "m2")
    data = json.loads((d2 / "config.json").read_text())
    data["hidden"] = [7]
    (d2 / "config.json").write_text(json.dumps(data))
    with pytest.raises(ModelError, match="shape"):
        load_model(d2)


def test_windows_beyond_audio(model_dir: Path) -> None:
    model = load_model(model_dir)
    wins = plan_windows(4.0, [])
    with pytest.raises(ModelError, match="after the audio"):
        predict_windows(model, np.zeros(16000, np.float32), 16000, wins)


def test_empty_window_list(model_dir: Path) -> None:
    p = predict_windows(load_model(model_dir), np.zeros(100, np.float32), 16000, [])
    assert p.probabilities.shape == (0, 4) and len(p) == 0 and p.labels == []

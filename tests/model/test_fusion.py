"""The fusion kind with tiny random encoders, through the same load path users take."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.errors import ModelError
from contact_viewer.model import (
    EncoderRefs,
    FusionSettings,
    ModelCache,
    ModelConfig,
    load_model,
    predict_windows,
    train_model,
)
from contact_viewer.segments.windows import plan_windows

CONTACT = ("leaf", "twig", "trunk")


def tiny_config(enc: Any, *, vit: bool = True, tokens: str = "per_encoder") -> ModelConfig:
    return ModelConfig(
        kind="fusion",
        encoders=EncoderRefs(ast=str(enc.ast), clap=str(enc.clap),
                             vit=str(enc.vit) if vit else None),
        fusion=FusionSettings(d_model=16, n_heads=2, ff_dim=32, n_layers=1,
                              tokens=tokens))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def bags(synth_audio: Callable[..., Any],
         frames: Callable[..., Callable[[float], np.ndarray]]) -> list[tuple[Any, ...]]:
    out = []
    for i in range(3):
        s = synth_audio(CONTACT[i], "probe", 16000, 20 + i, duration_s=3.0)
        out.append((f"bag{i}", s.audio, s.sr, plan_windows(s.duration_s, s.segments),
                    frames(i), s.noise_ref))
    return out


@pytest.fixture(scope="module")
def fusion_dir(tmp_path_factory: pytest.TempPathFactory, tiny_encoders: Any,
               bags: list[tuple[Any, ...]]) -> Path:
    out = tmp_path_factory.mktemp("fusion")
    train_model("fusion", bags, out_dir=out, config=tiny_config(tiny_encoders), epochs=3,
                val_fraction=0.0, batch_size=4)
    return out


def test_load_and_predict(fusion_dir: Path, bags: list[tuple[Any, ...]]) -> None:
    cfg = json.loads((fusion_dir / "config.json").read_text())
    # Head sizes were read from the loaded encoders, not constants.
    assert cfg["fusion"]["input_dims"] == {"ast": 32, "clap": 16, "vit": 32}
    model = load_model(fusion_dir, classes=("leaf", "twig", "trunk", "ambient"), window_s=0.8)
    _, audio, sr, wins, frame_at, ref = bags[0]
    p = predict_windows(model, audio, sr, wins, frame_at=frame_at, noise_ref=ref)
    assert p.probabilities.shape == (len(wins), 4) and p.probabilities.dtype == np.float32
    np.testing.assert_allclose(p.probabilities.sum(axis=1), 1.0, atol=1e-5)
    again = predict_windows(load_model(fusion_dir), audio, sr, wins, frame_at=frame_at,
                            noise_ref=ref)
    np.testing.assert_allclose(again.probabilities, p.probabilities, atol=1e-6)


def test_needs_images(fusion_dir: Path, bags: list[tuple[Any, ...]]) -> None:
    _, audio, sr, wins, _, _ = bags[0]
    with pytest.raises(ModelError, match="needs camera images"):
        predict_windows(load_model(fusion_dir), audio, sr, wins, frame_at=None)
    with pytest.raises(ModelError, match="no camera frame"):
        predict_windows(load_model(fusion_dir), audio, sr, wins, frame_at=lambda t: None)


def test_missing_encoder_names_it_and_where(fusion_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="CLAP encoder not found") as err:
        load_model(fusion_dir, encoders={"clap": tmp_path / "no_clap"})
    assert err.value.path == tmp_path / "no_clap"
    (tmp_path / "ast").mkdir()
    (tmp_path / "ast" / "config.json").write_text("{}")
    with pytest.raises(ModelError, match=r"AST encoder directory has no \.safetensors"):
        load_model(fusion_dir, encoders={"ast": tmp_path / "ast"})


def test_other_sized_encoder_is_refused(fusion_dir: Path, tiny_encoders: Any,
                                        bags: list[tuple[Any, ...]], tmp_path: Path) -> None:
    import timm

    vit = timm.create_model("vit_base_patch16_224", pretrained=False, num_classes=0,
                            embed_dim=64, depth=1, num_heads=2, mlp_ratio=2.0)
    timm.models.save_for_hf(vit, tmp_path / "vit64", safe_serialization=True)
    model = load_model(fusion_dir, encoders={"vit": tmp_path / "vit64"})
    _, audio, sr, wins, frame_at, _ = bags[0]
    with pytest.raises(ModelError, match="64-d embeddings, this model was trained on 32-d"):
        predict_windows(model, audio, sr, wins, frame_at=frame_at)


def test_audio_only_fusion_from_a_vit_file_and_per_modality(
        tmp_path: Path, tiny_encoders: Any, bags: list[tuple[Any, ...]]) -> None:
    # One bag, its first three windows: this test is about plumbing, not accuracy.
    name, audio, sr, wins, frame_at, _ = bags[1]
    wins = wins[:3]
    train_model("fusion", [(name, audio, sr, wins)], out_dir=tmp_path / "a", epochs=1,
                val_fraction=0.0, config=tiny_config(tiny_encoders, vit=False))
    p = predict_windows(load_model(tmp_path / "a"), audio, sr, wins)
    assert p.probabilities.shape == (len(wins), 4)

    cfg = tiny_config(tiny_encoders, tokens="per_modality")
    cfg = replace(cfg, encoders=replace(cfg.encoders, vit=str(tiny_encoders.vit_file), vit_args={
        "embed_dim": 32, "depth": 1, "num_heads": 2, "mlp_ratio": 2.0}))
    train_model("fusion", [(name, audio, sr, wins, frame_at)], out_dir=tmp_path / "b",
                epochs=1, val_fraction=0.0, config=cfg)
    p = predict_windows(load_model(tmp_path / "b"), audio, sr, wins, frame_at=frame_at)
    assert p.probabilities.shape == (len(wins), 4)


def test_cache_hit_identical_and_embeddings_reused(fusion_dir: Path, tmp_path: Path,
                                                   bags: list[tuple[Any, ...]]) -> None:
    cache = ModelCache(tmp_path / "cache")
    model = load_model(fusion_dir)
    _, audio, sr, wins, frame_at, ref = bags[2]
    key = {"bag": {"size": 1, "blake2b_sampled": "ff"}}
    first = predict_windows(model, audio, sr, wins, frame_at=frame_at, noise_ref=ref,
                            cache_key=key, cache=cache)
    hit = predict_windows(model, audio, sr, wins, frame_at=frame_at, noise_ref=ref,
                          cache_key=key, cache=cache)
    assert hit.from_cache and not first.from_cache
    np.testing.assert_array_equal(hit.probabilities, first.probabilities)
    # A retrained head (other model id) reuses the cached embeddings: no encoder runs.
    (cache.directory / "predictions").rename(tmp_path / "old_predictions")

    def boom(*args: object, **kwargs: object) -> None:
        raise AssertionError("encoders should not run on a cached bag")

    model.encoders.embed = boom  # type: ignore[attr-defined, method-assign]
    again = predict_windows(model, audio, sr, wins, frame_at=frame_at, noise_ref=ref,
                            cache_key=key, cache=cache)
    np.testing.assert_allclose(again.probabilities, first.probabilities, atol=1e-6)



#: Smallest change of a class probability counted as "changed" (float32 round-off is ~1e-7;
#: the changes measured in the test below were 2.6e-4 to 0.2).
CHANGED = 1e-5


def _changes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per window, the largest change of a class probability."""
    out: np.ndarray = np.abs(a - b).max(axis=1)
    return out


def test_every_input_changes_the_output(fusion_dir: Path, bags: list[tuple[Any, ...]]) -> None:
    """Another bag's audio (same camera frames) and another camera's frames (same audio)
    change every window's probabilities; so does each encoder's embedding alone, swapped for
    the next window's. A head that drops an input passes the shape, sum and repeatability
    checks above, not this."""
    model = load_model(fusion_dir)
    _, audio, sr, wins, frame_at, ref = bags[0]
    wins = wins[:3]  # three windows: each encoder runs three times here
    other_audio, other_frames = bags[1][1], bags[1][4]
    embeddings = model.embed(audio, sr, wins, frame_at=frame_at, noise_ref=ref)
    probabilities = model.classify(embeddings)
    heard = predict_windows(model, other_audio, sr, wins, frame_at=frame_at, noise_ref=ref)
    seen = predict_windows(model, audio, sr, wins, frame_at=other_frames, noise_ref=ref)
    assert (_changes(probabilities, heard.probabilities) > CHANGED).all()
    assert (_changes(probabilities, seen.probabilities) > CHANGED).all()
    for name in ("ast", "clap", "vit"):
        swapped = {**embeddings, name: np.roll(embeddings[name], 1, axis=0)}
        assert not np.array_equal(swapped[name], embeddings[name])
        change = _changes(probabilities, model.classify(swapped))
        assert (change > CHANGED).all(), (name, change)


@pytest.fixture
def one_thread() -> Iterator[None]:
    """torch on one thread (as train_model sets for the features kind): on a shared, loaded
    machine two threads made this test's training 7 times slower."""
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.mark.parametrize("informative", ["ast", "clap", "vit"])
def test_the_head_learns_from_each_input_alone(one_thread: None, informative: str) -> None:
    """Two classes told apart by one encoder's embedding only (the others are noise): the
    fusion head, fitted as train_model fits it, classifies windows it has not seen by that
    embedding (a head that zeroes it scores about 0.56 here)."""
    from contact_viewer.model.train import _fit

    dims = {"ast": 32, "clap": 16, "vit": 32}
    cfg = ModelConfig(kind="fusion")
    cfg = replace(cfg, classes=("leaf", "ambient"), fusion=replace(
        cfg.fusion, d_model=16, n_heads=2, ff_dim=32, n_layers=1, input_dims=dims))
    rng = np.random.default_rng(7)
    direction = rng.standard_normal(dims[informative]).astype(np.float32)
    direction *= 3.0 / np.linalg.norm(direction)

    def windows(n: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
        y = rng.integers(0, 2, n)
        x = {k: rng.standard_normal((n, d)).astype(np.float32) for k, d in dims.items()}
        x[informative] += np.where(y[:, None] == 0, direction, -direction)
        return x, y.astype(np.int64)

    x_train, y_train = windows(48)
    x_unseen, y_unseen = windows(64)
    metrics = _fit("fusion", cfg, x_train, y_train, x_unseen, y_unseen, seed=0, epochs=12,
                   lr=1e-2, weight_decay=0.0, batch_size=16, patience=12)[4]
    assert metrics["val"].accuracy >= 0.9, metrics["val"].accuracy

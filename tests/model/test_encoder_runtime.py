"""Fast encoder inputs and the run-time settings, against the encoders' own reference paths.

The references are what the checkpoints' feature extractors and the untrimmed AST give;
the tiny random encoders of ``conftest.py`` run the same code as base-size ones.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.errors import ParameterError
from contact_viewer.model import EncoderRefs, FusionSettings, ModelConfig
from contact_viewer.model.device import EncoderRuntime, resolve_device
from contact_viewer.model.encoder_inputs import ast_frame_count, clap_log_mel
from contact_viewer.model.encoders import FusionEncoders
from contact_viewer.segments.windows import plan_windows


def encoders(enc: Any, *, ast_frames: str = "window", batch: int = 8) -> FusionEncoders:
    cfg = ModelConfig(kind="fusion",
                      fusion=FusionSettings(ast_frames=ast_frames))  # type: ignore[arg-type]
    return FusionEncoders(cfg, {"ast": enc.ast, "clap": enc.clap, "vit": enc.vit},
                          EncoderRuntime(device="cpu", batch_size=batch))


@pytest.fixture(scope="module")
def bag(synth_audio: Callable[..., Any]) -> Any:
    return synth_audio("twig", "robot", 22050, 5, duration_s=4.0)


@pytest.mark.parametrize("ast_frames", ["window", "checkpoint"])
def test_batched_equals_one_window_at_a_time(tiny_encoders: Any, bag: Any,
                                             frames: Callable[..., Any], ast_frames: str) -> None:
    wins = plan_windows(bag.duration_s, bag.segments)
    assert len(wins) >= 8
    frame_at = frames(3)
    batched = encoders(tiny_encoders, ast_frames=ast_frames, batch=8).embed(
        bag.audio, bag.sr, wins, frame_at=frame_at, noise_ref=bag.noise_ref)
    single = encoders(tiny_encoders, ast_frames=ast_frames, batch=1).embed(
        bag.audio, bag.sr, wins, frame_at=frame_at, noise_ref=bag.noise_ref)
    assert set(batched) == {"ast", "clap", "vit"}
    for name in batched:
        assert batched[name].shape == (len(wins), single[name].shape[1])
        np.testing.assert_allclose(batched[name], single[name], atol=1e-4, rtol=0)
        # Different windows give different embeddings (the comparison is not vacuous).
        assert np.abs(single[name][0] - single[name][-1]).max() > 1e-3


def test_ast_on_the_window_frames_keeps_every_real_patch(tiny_encoders: Any) -> None:
    import torch
    from transformers import ASTFeatureExtractor, ASTModel

    full = ASTModel.from_pretrained(tiny_encoders.ast, local_files_only=True).eval()
    fe_full = ASTFeatureExtractor.from_pretrained(tiny_encoders.ast, local_files_only=True)
    enc = encoders(tiny_encoders)
    trimmed, fe_trim = enc._model("ast"), enc._extractors["ast"]
    clip = np.random.default_rng(1).standard_normal(12800).astype(np.float32) * 0.1  # 0.8 s
    n = ast_frame_count(12800, 16000)
    assert n == 78 and fe_trim.max_length == 78 and trimmed.config.max_length == 78
    x_full = fe_full(clip, sampling_rate=16000, return_tensors="pt")["input_values"]
    x_trim = fe_trim(clip, sampling_rate=16000, return_tensors="pt")["input_values"]
    # The extractor's real frames are the first 78; the rest of the checkpoint's 96 is padding.
    assert x_full.shape == (1, 96, 32) and x_trim.shape == (1, 78, 32)
    torch.testing.assert_close(x_trim, x_full[:, :78])
    pad = x_full[0, 78:]
    assert torch.all(pad == pad[0]) and not torch.all(x_full[0, 77] == pad[0])
    with torch.inference_mode():
        e_full = full.embeddings(x_full)
        e_trim = trimmed.embeddings(x_trim)
    f_dim = (32 - 16) // 10 + 1
    # Patch (f, t) sits at token 2 + f * T + t: 9 time columns padded, 7 for the window.
    grid_full = e_full[0, 2:].reshape(f_dim, 9, -1)
    grid_trim = e_trim[0, 2:].reshape(f_dim, 7, -1)
    torch.testing.assert_close(grid_trim, grid_full[:, :7], atol=1e-6, rtol=0)
    torch.testing.assert_close(e_trim[0, :2], e_full[0, :2], atol=1e-6, rtol=0)


def test_ast_frames_setting_changes_the_embedding_id(tiny_encoders: Any) -> None:
    assert encoders(tiny_encoders).embedding_id != \
        encoders(tiny_encoders, ast_frames="checkpoint").embedding_id


@pytest.mark.parametrize("seconds", [0.8, 1.013, 3.7, 10.0])
def test_clap_log_mel_equals_the_extractor(tiny_encoders: Any, seconds: float) -> None:
    from transformers import ClapFeatureExtractor

    fe = ClapFeatureExtractor.from_pretrained(tiny_encoders.clap, local_files_only=True)
    rng = np.random.default_rng(round(seconds * 1000))
    clips = [(0.1 * rng.standard_normal(round(seconds * 48000))).astype(np.float32)
             for _ in range(3)]
    clips[1][:2000] = 0.0  # a silent stretch reaches the 1e-10 floor
    ref = fe(clips, sampling_rate=48000, truncation="rand_trunc",
             return_tensors="np")["input_features"]
    ours = clap_log_mel(clips, fe)
    assert ours.shape == ref.shape == (3, 1, 1001, 64)
    np.testing.assert_allclose(ours, ref, atol=1e-4, rtol=0)


def test_device_choices(tiny_encoders: Any) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is present: the no-GPU refusals cannot be checked here")
    assert resolve_device(EncoderRuntime(device="auto")) == "cpu"
    assert encoders(tiny_encoders).device == "cpu"
    with pytest.raises(ParameterError, match="--device cuda: torch sees no GPU"):
        resolve_device(EncoderRuntime(device="cuda"))
    with pytest.raises(ParameterError, match="half precision runs on a GPU only"):
        resolve_device(EncoderRuntime(device="cpu", half=True))
    resolve_device(EncoderRuntime(device="cpu", threads=1))
    assert torch.get_num_threads() == 1
    resolve_device(EncoderRuntime(device="cpu"))


@pytest.mark.parametrize("bad", [{"batch_size": 0}, {"batch_size": 2.5}, {"device": "tpu"},
                                 {"threads": 0}])
def test_runtime_refuses(bad: dict[str, Any]) -> None:
    with pytest.raises(ParameterError):
        EncoderRuntime(**bad)


def test_config_written_before_ast_frames_loads_padded(tmp_path: Path) -> None:
    cfg = ModelConfig(kind="fusion", encoders=EncoderRefs(ast="ast"))
    cfg.save(tmp_path)
    assert ModelConfig.load(tmp_path).fusion.ast_frames == "window"
    data = json.loads((tmp_path / "config.json").read_text())
    del data["fusion"]["ast_frames"]
    (tmp_path / "config.json").write_text(json.dumps(data))
    assert ModelConfig.load(tmp_path).fusion.ast_frames == "checkpoint"

"""Fixtures of the model tests: synthetic contact-mic signals and tiny random encoders.

Signals come from :mod:`contact_viewer.synthetic.sounds` (the same timbres the demo bags
use), mixed in memory: no bag is written, so a signal costs milliseconds.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from contact_viewer.segments.segment import Segment
from contact_viewer.synthetic.sounds import background_noise, contact_sound


@dataclass
class SynthAudio:
    """A mixed signal with its ground-truth intervals (seconds) and a noise reference."""

    audio: np.ndarray
    sr: int
    segments: list[Segment]
    noise_ref: np.ndarray
    label: str

    @property
    def duration_s(self) -> float:
        return len(self.audio) / self.sr


def synth(label: str, embodiment: str, sr: int, seed: int, *, duration_s: float = 8.0,
          gain: float = 1.0) -> SynthAudio:
    """Noise of ``embodiment`` with contacts of ``label`` (1.2-2.2 s, gaps 1-2 s)."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * sr)
    y = background_noise(n, sr, embodiment=embodiment, rng=rng).astype(np.float32)  # type: ignore[arg-type]
    segments: list[Segment] = []
    t = float(rng.uniform(0.8, 1.6))
    last = 0.0
    while True:
        length = float(rng.uniform(1.2, 2.2))
        if t + length > duration_s - 0.5:
            break
        a, b = round(t * sr), round((t + length) * sr)
        y[a:b] += gain * float(rng.uniform(0.6, 1.4)) * contact_sound(label, b - a, sr, rng)
        segments.append(Segment(last, t, False, "ambient"))
        segments.append(Segment(t, t + length, True, label))
        last = t + length
        t += length + float(rng.uniform(1.0, 2.0))
    segments.append(Segment(last, duration_s, False, "ambient"))
    ref = background_noise(2 * sr, sr, embodiment=embodiment, rng=rng)  # type: ignore[arg-type]
    return SynthAudio(y, sr, segments, ref, label)


@pytest.fixture(scope="session")
def synth_audio() -> Callable[..., SynthAudio]:
    """``synth_audio(label, embodiment, sr, seed, duration_s=8, gain=1)``."""
    return synth


def random_frames(seed: int = 0, size: tuple[int, int] = (48, 64)) -> Callable[[float], np.ndarray]:
    """A frame source: a fixed random RGB picture per tenth of a second."""

    def frame_at(t_s: float) -> np.ndarray:
        rng = np.random.default_rng([seed, round(t_s * 10)])
        return rng.integers(0, 256, size=(*size, 3), dtype=np.uint8)

    return frame_at


@pytest.fixture(scope="session")
def frames() -> Callable[..., Callable[[float], np.ndarray]]:
    return random_frames


@dataclass
class TinyEncoders:
    """Paths of tiny random-weight encoders saved the way real checkpoints are."""

    ast: Path
    clap: Path
    vit: Path
    vit_file: Path

    def fusion_args(self, folder: Path, *, vit: bool = False) -> list[str]:
        """Command-line options for a tiny ``fusion`` model on these encoders: its head's
        config (:data:`TINY_FUSION`) written to ``folder/tiny.json``, and the encoders'
        folders (AST, CLAP; ViT with ``vit``, else the model runs without images)."""
        config = folder / "tiny.json"
        config.write_text(json.dumps(TINY_FUSION))
        args = ["--model-config", str(config), "--ast", str(self.ast), "--clap", str(self.clap)]
        return args + (["--vit", str(self.vit)] if vit else [])


#: A fusion head small enough for the tests (one layer, 16 wide).
TINY_FUSION = {"fusion": {"d_model": 16, "n_heads": 2, "ff_dim": 32, "n_layers": 1}}


@pytest.fixture(scope="session")
def tiny_encoders(tmp_path_factory: pytest.TempPathFactory) -> TinyEncoders:
    """AST, CLAP (with its feature extractor) and timm ViT, ~1 ms a window each."""
    import timm
    import torch
    from safetensors.torch import save_file
    from transformers import (
        ASTConfig,
        ASTFeatureExtractor,
        ASTModel,
        ClapAudioConfig,
        ClapAudioModelWithProjection,
        ClapFeatureExtractor,
    )
    from transformers.utils import logging as hf_logging

    hf_logging.disable_progress_bar()
    root = tmp_path_factory.mktemp("encoders")
    torch.manual_seed(0)
    ast_dir = root / "ast"
    ASTModel(ASTConfig(hidden_size=32, num_hidden_layers=1, num_attention_heads=2,
                       intermediate_size=64, max_length=96, num_mel_bins=32)
             ).save_pretrained(ast_dir)
    ASTFeatureExtractor(num_mel_bins=32, max_length=96).save_pretrained(ast_dir)
    clap_dir = root / "clap"
    ClapAudioModelWithProjection(ClapAudioConfig(
        patch_embeds_hidden_size=8, hidden_size=64, depths=[1, 1, 1, 1],
        num_attention_heads=[1, 1, 2, 2], projection_dim=16)).save_pretrained(clap_dir)
    ClapFeatureExtractor().save_pretrained(clap_dir)
    vit = timm.create_model("vit_base_patch16_224", pretrained=False, num_classes=0,
                            embed_dim=32, depth=1, num_heads=2, mlp_ratio=2.0)
    vit_dir = root / "vit"
    timm.models.save_for_hf(vit, vit_dir, safe_serialization=True)
    vit_file = root / "vit_tiny.safetensors"
    save_file({k: v.contiguous() for k, v in vit.state_dict().items()}, str(vit_file))
    return TinyEncoders(ast_dir, clap_dir, vit_dir, vit_file)

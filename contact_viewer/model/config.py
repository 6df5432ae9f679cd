"""A model's configuration (``config.json`` in its directory), validated on load and save.

A model is a directory::

    config.json          this dataclass as JSON
    model.safetensors    the trained weights (features kind: MLP + feature_mean/feature_std;
                         fusion kind: projections, fusion transformer and head only)
    metrics.json         optional, written by training

Encoder references of the fusion kind are local paths; a relative one is resolved against
the model directory, so a model can carry its encoders inside itself (``encoders/ast``).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from contact_viewer.errors import ModelError
from contact_viewer.fsio import atomic_write_text
from contact_viewer.segments.classes import CLASSES

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
METRICS_FILE = "metrics.json"

#: Bumped when a change makes old model directories unreadable.
FORMAT_VERSION = 1

ModelKind = Literal["features", "fusion"]
ENCODER_NAMES: tuple[str, ...] = ("ast", "clap", "vit")


@dataclass(frozen=True)
class FeatureSettings:
    """Handcrafted features (features kind).

    Attributes:
        n_fft: STFT size, samples at ``ModelConfig.sample_rate``.
        hop_length: STFT hop, samples.
        n_mels: mel bands behind the MFCCs.
        n_mfcc: MFCCs (mean and std of each become features).
        band_edges_hz: edges of the band energies, Hz, increasing; the last is capped at
            Nyquist.
        rolloff: spectral roll-off fraction in (0, 1).
        noise_percentile: the quietest this-percent of frames of a bag make its noise floor
            when no noise-reference recording is given, in (0, 100).
        subtract_floor: subtract the floor's power spectrum before the spectral-shape
            features (spectral subtraction), which removes a stationary hum.
        gate_ratio: with ``subtract_floor``, a time-frequency bin whose power is below
            ``gate_ratio`` times the floor's is zeroed (spectral gating; 3 = 4.8 dB).
        image_stats: append mean R, G, B and brightness of the frame at each window's centre.
    """

    n_fft: int = 1024
    hop_length: int = 256
    n_mels: int = 40
    n_mfcc: int = 20
    band_edges_hz: tuple[float, ...] = (0.0, 200.0, 400.0, 800.0, 1600.0, 3200.0, 6400.0,
                                        11025.0)
    rolloff: float = 0.85
    noise_percentile: float = 20.0
    subtract_floor: bool = True
    gate_ratio: float = 3.0
    image_stats: bool = False

    def validate(self) -> list[str]:
        problems = []
        if self.n_fft < 16 or self.n_fft & (self.n_fft - 1):
            problems.append(f"features.n_fft={self.n_fft} must be a power of two >= 16")
        if not 1 <= self.hop_length <= self.n_fft:
            problems.append(f"features.hop_length={self.hop_length} must be in [1, n_fft]")
        if not 1 <= self.n_mfcc <= self.n_mels:
            problems.append(f"features.n_mfcc={self.n_mfcc} must be in [1, n_mels={self.n_mels}]")
        edges = list(self.band_edges_hz)
        if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
            problems.append("features.band_edges_hz must be >= 2 increasing frequencies")
        if not 0 < self.rolloff < 1:
            problems.append(f"features.rolloff={self.rolloff} must be in (0, 1)")
        if not self.gate_ratio >= 1:
            problems.append(f"features.gate_ratio={self.gate_ratio} must be >= 1")
        if not 0 < self.noise_percentile < 100:
            problems.append(f"features.noise_percentile={self.noise_percentile} must be in "
                            "(0, 100)")
        return problems


@dataclass(frozen=True)
class EncoderRefs:
    """Where the frozen encoders of the fusion kind live (local paths only).

    Attributes:
        ast: a transformers AST checkpoint directory (``ASTModel``), or None to leave AST out.
        clap: a transformers CLAP checkpoint directory holding the feature extractor's
            ``preprocessor_config.json`` too, or None.
        vit: a timm weights file (``.safetensors``) or a directory holding
            ``model.safetensors`` (and optionally timm's ``config.json``), or None for an
            audio-only model.
        vit_arch: timm architecture name.
        vit_args: extra ``timm.create_model`` keyword arguments (a tiny test ViT's sizes).
    """

    ast: str | None = None
    clap: str | None = None
    vit: str | None = None
    vit_arch: str = "vit_base_patch16_224"
    vit_args: dict[str, Any] = field(default_factory=dict)

    def named(self) -> dict[str, str]:
        """Encoder name -> reference, for the encoders in use."""
        return {n: getattr(self, n) for n in ENCODER_NAMES if getattr(self, n) is not None}

    def with_refs(self, refs: Mapping[str, str | None]) -> EncoderRefs:
        """These references with ``refs`` (encoder name -> path, or None to leave it out) in
        their place; ModelError for a name that is not an encoder."""
        unknown = sorted(set(refs) - set(ENCODER_NAMES))
        if unknown:
            raise ModelError(f"unknown encoder name(s) {unknown}; known: "
                             f"{', '.join(ENCODER_NAMES)}")
        return dataclasses.replace(self, ast=refs.get("ast", self.ast),
                                   clap=refs.get("clap", self.clap), vit=refs.get("vit", self.vit))


@dataclass(frozen=True)
class FusionSettings:
    """The paper's fusion transformer and the audio preprocessing in front of the encoders.

    Attributes:
        tokens: ``per_encoder`` (the paper's text: one token each for AST, CLAP, ViT) or
            ``per_modality`` (the authors' code: audio = AST ++ CLAP, and image).
        d_model, n_layers, n_heads, ff_dim, dropout: the TransformerEncoder (GELU).
        input_dims: embedding size per encoder, filled from the loaded encoders' configs at
            training time and checked against them when the model is used.
        rms_target: RMS each window is scaled to before the encoders (authors: 0.1), or None.
        denoise: spectral gating against the noise reference (signals.denoise, reference mode)
            when one is given, as in the authors' preprocessing.
        ast_sample_rate, clap_sample_rate: what the encoders' feature extractors expect, Hz.
        ast_frames: what AST sees of a window: ``window`` (its own frames, 78 for 0.8 s, with
            the checkpoint's position embeddings of those patches; ~15x faster at base size)
            or ``checkpoint`` (padded to the checkpoint's ``max_length``, 1024 frames: the
            extractor's default). A config.json written before this setting existed was
            trained on ``checkpoint`` and loads as such.
    """

    tokens: Literal["per_encoder", "per_modality"] = "per_encoder"
    d_model: int = 512
    n_layers: int = 2
    n_heads: int = 8
    ff_dim: int = 2048
    dropout: float = 0.1
    input_dims: dict[str, int] = field(default_factory=dict)
    rms_target: float | None = 0.1
    denoise: bool = True
    ast_sample_rate: int = 16000
    clap_sample_rate: int = 48000
    ast_frames: Literal["window", "checkpoint"] = "window"

    def validate(self) -> list[str]:
        problems = []
        if self.tokens not in ("per_encoder", "per_modality"):
            problems.append(f"fusion.tokens={self.tokens!r} must be per_encoder or per_modality")
        if self.ast_frames not in ("window", "checkpoint"):
            problems.append(f"fusion.ast_frames={self.ast_frames!r} must be window or checkpoint")
        for name in ("d_model", "n_layers", "n_heads", "ff_dim"):
            if getattr(self, name) < 1:
                problems.append(f"fusion.{name}={getattr(self, name)} must be >= 1")
        if self.n_heads >= 1 and self.d_model % self.n_heads:
            problems.append(f"fusion.d_model={self.d_model} must be divisible by "
                            f"n_heads={self.n_heads}")
        if not 0 <= self.dropout < 1:
            problems.append(f"fusion.dropout={self.dropout} must be in [0, 1)")
        if self.rms_target is not None and not self.rms_target > 0:
            problems.append(f"fusion.rms_target={self.rms_target} must be > 0 or null")
        bad = sorted(set(self.input_dims) - set(ENCODER_NAMES))
        if bad:
            problems.append(f"fusion.input_dims names unknown encoders {bad}")
        return problems


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a model, except its weights.

    Attributes:
        kind: ``features`` (handcrafted features + MLP) or ``fusion`` (frozen AST / CLAP /
            ViT + fusion transformer).
        classes: output order of the probabilities.
        window_s: window length the model was trained on, seconds.
        stride_s: default stride between windows, seconds.
        sample_rate: rate audio is resampled to before the handcrafted features, Hz.
        features: feature settings (features kind).
        hidden: MLP hidden sizes (features kind).
        dropout: MLP dropout (features kind).
        encoders: encoder paths (fusion kind).
        fusion: fusion settings (fusion kind).
        format_version: directory format version.
    """

    kind: ModelKind = "features"
    classes: tuple[str, ...] = CLASSES
    window_s: float = 0.8
    stride_s: float = 0.4
    sample_rate: int = 22050
    features: FeatureSettings = field(default_factory=FeatureSettings)
    hidden: tuple[int, ...] = (64, 32)
    dropout: float = 0.1
    encoders: EncoderRefs = field(default_factory=EncoderRefs)
    fusion: FusionSettings = field(default_factory=FusionSettings)
    format_version: int = FORMAT_VERSION

    def validate(self) -> list[str]:
        """Every problem found, as readable sentences (empty when valid)."""
        problems = []
        if self.kind not in ("features", "fusion"):
            problems.append(f"kind={self.kind!r} must be features or fusion")
        if len(self.classes) < 2 or len(set(self.classes)) != len(self.classes):
            problems.append(f"classes={list(self.classes)} must be >= 2 distinct names")
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            problems.append(f"window_s={self.window_s} must be > 0 seconds")
        if not (math.isfinite(self.stride_s) and self.stride_s > 0):
            problems.append(f"stride_s={self.stride_s} must be > 0 seconds")
        if self.sample_rate < 1000:
            problems.append(f"sample_rate={self.sample_rate} must be >= 1000 Hz")
        if any(h < 1 for h in self.hidden):
            problems.append(f"hidden={list(self.hidden)} sizes must be >= 1")
        if not 0 <= self.dropout < 1:
            problems.append(f"dropout={self.dropout} must be in [0, 1)")
        if self.format_version > FORMAT_VERSION:
            problems.append(f"format_version={self.format_version} is newer than this "
                            f"program understands ({FORMAT_VERSION})")
        problems += self.features.validate()
        if self.kind == "fusion":
            problems += self.fusion.validate()
            if not self.encoders.named():
                problems.append("a fusion model needs at least one of encoders.ast, "
                                "encoders.clap, encoders.vit")
        return problems

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["classes"] = list(self.classes)
        d["hidden"] = list(self.hidden)
        d["features"]["band_edges_hz"] = list(self.features.band_edges_hz)
        return d

    @classmethod
    def from_dict(cls, data: object, *, source: Path | str | None = None) -> ModelConfig:
        """Build and validate a config from parsed JSON; ModelError names every problem."""
        if not isinstance(data, dict):
            raise ModelError("model config must be a JSON object", path=source)
        try:
            d = dict(data)
            features = _sub(FeatureSettings, d.pop("features", {}), "features")
            if "band_edges_hz" in features:
                features["band_edges_hz"] = tuple(float(x) for x in features["band_edges_hz"])
            encoders = _sub(EncoderRefs, d.pop("encoders", {}), "encoders")
            fusion = _sub(FusionSettings, d.pop("fusion", {}), "fusion")
            if d.get("kind") == "fusion" and "ast_frames" not in fusion:
                fusion["ast_frames"] = "checkpoint"  # written before the setting: padded AST
            top = _sub(cls, d, "config")
            if "classes" in top:
                top["classes"] = tuple(str(c) for c in top["classes"])
            if "hidden" in top:
                top["hidden"] = tuple(int(h) for h in top["hidden"])
            cfg = cls(**top, features=FeatureSettings(**features),
                      encoders=EncoderRefs(**encoders), fusion=FusionSettings(**fusion))
            # Comparisons inside validate() raise TypeError on wrongly typed JSON values.
            problems = cfg.validate()
        except (TypeError, ValueError) as err:
            raise ModelError(f"invalid model config: {err}", path=source) from err
        if problems:
            raise ModelError("invalid model config: " + "; ".join(problems), path=source)
        return cfg

    def save(self, directory: Path | str) -> Path:
        """Write ``config.json`` into ``directory`` (created); returns its path."""
        problems = self.validate()
        if problems:
            raise ModelError("refusing to save an invalid model config: " + "; ".join(problems),
                             path=directory)
        return atomic_write_text(Path(directory) / CONFIG_FILE,
                                 json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n")

    @classmethod
    def load(cls, path: Path | str) -> ModelConfig:
        """Read a ``config.json`` (or the one inside a model directory)."""
        path = Path(path)
        if path.is_dir():
            path = path / CONFIG_FILE
        try:
            text = path.read_text()
        except FileNotFoundError as err:
            raise ModelError("model config not found", path=path) from err
        except OSError as err:
            raise ModelError(f"model config cannot be read: {err}", path=path) from err
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise ModelError(f"model config is not valid JSON: {err}", path=path) from err
        return cls.from_dict(data, source=path)

    def with_absolute_encoders(self) -> ModelConfig:
        """This config with its encoder references made absolute (a relative one read from
        the working folder): what ``train`` saves, since a saved config's relative references
        are read relative to its model directory."""
        absolute = {n: str(p.resolve()) for n in ENCODER_NAMES
                    if (p := self.resolve_encoder(n, None)) is not None}
        return dataclasses.replace(self, encoders=self.encoders.with_refs(absolute))

    def resolve_encoder(self, name: str, model_dir: Path | None) -> Path | None:
        """Absolute path of encoder ``name`` (relative references are model-dir relative)."""
        ref = getattr(self.encoders, name)
        if ref is None:
            return None
        p = Path(ref).expanduser()
        if not p.is_absolute() and model_dir is not None:
            p = model_dir / p
        return p


def _sub(kind: type, data: object, where: str) -> dict[str, Any]:
    """Check a JSON object's keys against a dataclass's fields (typos are errors)."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a JSON object")
    names = {f.name for f in dataclasses.fields(kind)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)} in {where}")
    return dict(data)

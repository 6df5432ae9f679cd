"""The frozen encoders of the paper's ``fusion`` kind: AST, CLAP and ViT-B/16 embeddings of
each window (the trained head that fuses them is :mod:`.fusion`).

Per window (``window_s`` seconds of audio and the camera frame nearest its centre):

- AST (transformers ``ASTModel``): the window at 16 kHz through the checkpoint's own
  ``ASTFeatureExtractor`` (128 mels x the window's 78 frames, ``fusion.ast_frames =
  "window"``; or padded to the checkpoint's 1024, ``"checkpoint"``; see
  :mod:`.encoder_inputs`) -> ``pooler_output`` (hidden_size, 768).
- CLAP audio (``ClapAudioModelWithProjection``): the window at 48 kHz through the checkpoint's
  ``ClapFeatureExtractor`` settings with ``truncation="rand_trunc"`` (the unfused HTSAT-base
  takes one mel channel; its log-mel computed for a whole batch at once) -> ``audio_embeds``
  (projection_dim, 512), not normalised.
- ViT (timm, ``num_classes=0``): the frame resized / cropped / normalised by the model's own
  data config -> (num_features, 768).

Each embedding is projected to a ``d_model`` token (sizes read from the loaded encoders'
configs, never constants), learned positional embeddings are added, a TransformerEncoder
fuses them, the tokens are mean-pooled and an MLP head gives the logits. Only the head is
trained; the encoders stay frozen, so their embeddings are computed once and cached.

Before the encoders, as in the authors' preprocessing: spectral gating against the noise
reference when one is given (``fusion.denoise``), and each window scaled to RMS
``fusion.rms_target``.

Encoders run in inference mode, batched, on the device of an
:class:`~.device.EncoderRuntime` (float16 on a GPU when asked). After each batch the
observers of this process (:func:`observe_batches`) hear the windows done of the call's
total, and :data:`ENCODER_CALLS` counts every window and batch the encoders ran.

torch, transformers and timm are imported inside the functions that need them (~3-7 s).
Encoders load from local paths only (``local_files_only=True``, safetensors only: no pickle).
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.base import Embeddings, FrameSource, json_digest, sampled_tree_digest
from contact_viewer.model.config import ENCODER_NAMES, ModelConfig
from contact_viewer.model.device import EncoderRuntime, resolve_device
from contact_viewer.model.encoder_inputs import ast_frame_count, clap_log_mel, trim_ast_to_frames
from contact_viewer.segments.windows import Window
from contact_viewer.signals.resample import resample

_HF_WEIGHTS = "model.safetensors"

#: Called after each batch of :meth:`FusionEncoders.embed`: (windows done, windows in the call).
BatchObserver = Callable[[int, int], None]
_OBSERVERS: list[BatchObserver] = []


@dataclass
class EncoderCalls:
    """What the encoders ran in this process: windows embedded and forward batches."""

    windows: int = 0
    batches: int = 0


#: Every window and batch :meth:`FusionEncoders.embed` ran in this process (a cache hit
#: adds nothing).
ENCODER_CALLS = EncoderCalls()


@contextlib.contextmanager
def observe_batches(observer: BatchObserver) -> Iterator[None]:
    """Within the block, ``observer(done, total)`` hears every batch the encoders finish in
    this process (a progress bar within a bag)."""
    _OBSERVERS.append(observer)
    try:
        yield
    finally:
        _OBSERVERS.remove(observer)


@contextlib.contextmanager
def _quiet_transformers() -> Iterator[None]:
    """Silence transformers' progress bars and 'unexpected keys' notes while loading."""
    from transformers.utils import logging as hf_logging

    level = hf_logging.get_verbosity()
    hf_logging.set_verbosity_error()
    hf_logging.disable_progress_bar()
    try:
        yield
    finally:
        hf_logging.set_verbosity(level)
        hf_logging.enable_progress_bar()


def _check_hf_dir(name: str, path: Path, *, need_preprocessor: bool) -> None:
    what = {"ast": "AST", "clap": "CLAP"}[name]
    if not path.is_dir():
        raise ModelError(f"{what} encoder not found: expected a transformers checkpoint "
                         f"directory (config.json + {_HF_WEIGHTS})", path=path)
    if not (path / "config.json").is_file():
        raise ModelError(f"{what} encoder directory has no config.json", path=path)
    if not any(path.glob("*.safetensors")):
        raise ModelError(f"{what} encoder directory has no .safetensors weights (pickled "
                         "pytorch_model.bin files are not loaded; convert them to safetensors)",
                         path=path)
    if need_preprocessor and not (path / "preprocessor_config.json").is_file():
        raise ModelError(f"{what} encoder directory has no preprocessor_config.json (its "
                         "feature extractor's mel settings must come from the checkpoint)",
                         path=path)


def _vit_weights_file(path: Path) -> Path:
    if path.is_file():
        return path
    for candidate in ("model.safetensors", "pytorch_model.bin", "model.pth"):
        if (path / candidate).is_file():
            return path / candidate
    raise ModelError("ViT encoder directory holds no model.safetensors (or pytorch_model.bin)",
                     path=path)


def check_encoder_paths(paths: Mapping[str, Path]) -> None:
    """Cheap existence checks of every encoder reference (no weights are read)."""
    for name, path in paths.items():
        if name in ("ast", "clap"):
            _check_hf_dir(name, path, need_preprocessor=name == "clap")
        elif not path.exists():
            raise ModelError("ViT encoder not found: expected a timm weights file "
                             "(.safetensors) or a directory holding model.safetensors", path=path)
        else:
            _vit_weights_file(path)


def _load_state_dict(path: Path) -> dict[str, Any]:
    if path.suffix == ".safetensors":
        from safetensors.torch import load_file

        return load_file(str(path))
    import torch

    # weights_only=True: plain tensors only, never arbitrary pickled objects.
    state = torch.load(path, map_location="cpu", weights_only=True)
    return dict(state.get("state_dict", state) if isinstance(state, dict) else state)


class FusionEncoders:
    """The frozen encoders, loaded on first use.

    Args:
        config: model config (its ``encoders`` and ``fusion`` settings).
        paths: encoder name -> resolved local path, for the encoders in use.
        runtime: device, batch size, precision and threads (default: ``auto``, 8, float32).
    """

    def __init__(self, config: ModelConfig, paths: Mapping[str, Path],
                 runtime: EncoderRuntime | None = None) -> None:
        self.config = config
        self.runtime = runtime or EncoderRuntime()
        self._device: str | None = None
        if self.runtime.device == "cuda" or self.runtime.half:
            # Asked for a GPU: say at once when there is none, before any bag is read.
            self._device = resolve_device(self.runtime)
        self.paths = {n: Path(paths[n]) for n in ENCODER_NAMES if n in paths}
        if not self.paths:
            raise ModelError("a fusion model needs at least one encoder (ast, clap or vit)")
        check_encoder_paths(self.paths)
        self._models: dict[str, Any] = {}
        self._extractors: dict[str, Any] = {}
        self._vit_transform: Any = None
        self._id: str | None = None

    @property
    def names(self) -> list[str]:
        return list(self.paths)

    @property
    def uses_images(self) -> bool:
        return "vit" in self.paths

    @property
    def embedding_id(self) -> str:
        """Identity of the encoders' files and the preprocessing (sampled hashes, ~ms)."""
        if self._id is None:
            f = self.config.fusion
            self._id = json_digest({
                "files": {n: sampled_tree_digest(p) for n, p in self.paths.items()},
                "vit_arch": self.config.encoders.vit_arch,
                "vit_args": self.config.encoders.vit_args,
                "rms_target": f.rms_target, "denoise": f.denoise,
                "ast_sr": f.ast_sample_rate, "clap_sr": f.clap_sample_rate,
                "window_s": self.config.window_s, "ast_frames": f.ast_frames,
            })
        return self._id

    @property
    def device(self) -> str:
        """The torch device the encoders run on (``cpu`` or ``cuda``), resolved once."""
        if self._device is None:
            self._device = resolve_device(self.runtime)
        return self._device

    # -- loading ---------------------------------------------------------------------------

    def load(self) -> None:
        """Load every encoder now (otherwise the first :meth:`embed` does)."""
        for name in self.paths:
            self._model(name)

    def _model(self, name: str) -> Any:
        if name not in self._models:
            loader = {"ast": self._load_ast, "clap": self._load_clap, "vit": self._load_vit}[name]
            try:
                model = loader(self.paths[name])
            except ModelError:
                raise
            except (OSError, ValueError, RuntimeError, KeyError) as err:
                raise ModelError(f"{name.upper()} encoder cannot be loaded: {err}",
                                 path=self.paths[name]) from err
            model.eval()
            for p in model.parameters():
                p.requires_grad_(False)
            model.to(self.device)
            if self.runtime.half:
                model.half()
            self._models[name] = model
        return self._models[name]

    def _load_ast(self, path: Path) -> Any:
        from transformers import ASTFeatureExtractor, ASTModel

        with _quiet_transformers(), warnings.catch_warnings():
            # The AST extractor's own defaults (128 mels over 201 bins) trigger transformers'
            # "mel filter has all zero values" warning; it is not about this checkpoint.
            warnings.filterwarnings("ignore", message="At least one mel filter")
            model = ASTModel.from_pretrained(path, local_files_only=True, use_safetensors=True)
            if (path / "preprocessor_config.json").is_file():
                fe = ASTFeatureExtractor.from_pretrained(path, local_files_only=True)
            else:
                # The mel size and length must match the model's; derive them from it.
                fe = ASTFeatureExtractor(num_mel_bins=model.config.num_mel_bins,
                                         max_length=model.config.max_length)
        if (fe.num_mel_bins, fe.max_length) != (model.config.num_mel_bins,
                                                model.config.max_length):
            raise ModelError(f"AST feature extractor gives {fe.max_length} x {fe.num_mel_bins} "
                             f"mels, the model expects {model.config.max_length} x "
                             f"{model.config.num_mel_bins}", path=path)
        if fe.sampling_rate != self.config.fusion.ast_sample_rate:
            raise ModelError(f"AST feature extractor expects {fe.sampling_rate} Hz, config says "
                             f"fusion.ast_sample_rate={self.config.fusion.ast_sample_rate}",
                             path=path)
        if self.config.fusion.ast_frames == "window":
            n = round(self.config.window_s * self.config.fusion.ast_sample_rate)
            trim_ast_to_frames(model, fe, ast_frame_count(n, fe.sampling_rate))
        self._extractors["ast"] = fe
        return model

    def _load_clap(self, path: Path) -> Any:
        from transformers import ClapAudioModelWithProjection, ClapFeatureExtractor

        with _quiet_transformers():
            model = ClapAudioModelWithProjection.from_pretrained(path, local_files_only=True,
                                                                 use_safetensors=True)
            fe = ClapFeatureExtractor.from_pretrained(path, local_files_only=True)
        if fe.sampling_rate != self.config.fusion.clap_sample_rate:
            raise ModelError(f"CLAP feature extractor expects {fe.sampling_rate} Hz, config says "
                             f"fusion.clap_sample_rate={self.config.fusion.clap_sample_rate}",
                             path=path)
        self._extractors["clap"] = fe
        return model

    def _load_vit(self, path: Path) -> Any:
        import timm
        from timm.data.config import resolve_data_config
        from timm.data.transforms_factory import create_transform

        arch = self.config.encoders.vit_arch
        args = dict(self.config.encoders.vit_args)
        pretrained_cfg: dict[str, Any] | None = None
        meta = path / "config.json" if path.is_dir() else None
        if meta is not None and meta.is_file():
            # timm's own directory format (save_for_hf): architecture and sizes live there.
            info = json.loads(meta.read_text())
            arch = info.get("architecture", arch)
            args = {**info.get("model_args", {}), **args}
            pretrained_cfg = info.get("pretrained_cfg")
        args["num_classes"] = 0
        try:
            model = timm.create_model(arch, pretrained=False, **args)
        except RuntimeError as err:  # timm's "unknown model" is a RuntimeError
            raise ModelError(f"ViT architecture {arch!r} cannot be built: {err}",
                             path=path) from err
        state = _load_state_dict(_vit_weights_file(path))
        # A checkpoint with a classifier: drop it (num_classes=0 gives the pooled features).
        state = {k: v for k, v in state.items() if not k.startswith("head.")}
        missing, unexpected = model.load_state_dict(state, strict=False)
        if missing or unexpected:
            raise ModelError(f"ViT weights do not fit {arch}: missing {missing[:3]}, "
                             f"unexpected {unexpected[:3]}", path=path)
        data_cfg = resolve_data_config(
            {k: pretrained_cfg[k] for k in ("mean", "std", "input_size", "crop_pct",
                                            "interpolation") if k in pretrained_cfg}
            if pretrained_cfg else {}, model=model)
        self._vit_transform = create_transform(**data_cfg)
        return model

    def dims(self) -> dict[str, int]:
        """Embedding size per encoder, from the loaded models' configs."""
        out = {}
        for name in self.paths:
            m = self._model(name)
            if name == "ast":
                out[name] = int(m.config.hidden_size)
            elif name == "clap":
                out[name] = int(m.config.projection_dim)
            else:
                out[name] = int(m.num_features)
        return out

    # -- embedding -------------------------------------------------------------------------

    def _audio_windows(self, y: npt.NDArray[np.float32], sr: int,
                       windows: Sequence[Window]) -> list[npt.NDArray[np.float32]]:
        target = self.config.fusion.rms_target
        out = []
        for w in windows:
            a, b = w.sample_range(sr)
            if b > len(y):
                raise ModelError(f"window {w.start_s:.3f}-{w.end_s:.3f} s runs past the audio "
                                 f"({len(y) / sr:.3f} s)")
            clip = y[a:b].astype(np.float32)
            if target is not None:
                rms = float(np.sqrt(np.mean(clip.astype(np.float64) ** 2)))
                if rms > 0:
                    clip = clip * np.float32(target / rms)
            out.append(clip)
        return out

    def embed(self, audio: npt.NDArray[np.floating], sr: float, windows: Sequence[Window], *,
              frame_at: FrameSource | None = None,
              noise_ref: npt.NDArray[np.floating] | None = None,
              batch_size: int | None = None) -> Embeddings:
        """Frozen embeddings {encoder: (n, dim) float32} of every window.

        Args:
            audio: the bag's mono audio, shape (n,), at ``sr`` Hz.
            sr: sample rate of ``audio`` and ``noise_ref``, Hz.
            windows: the windows, seconds from the first sample.
            frame_at: camera frame (H, W, 3 uint8 RGB, or (H, W) mono) at a time in seconds,
                or None; required when the model uses ViT.
            noise_ref: noise-only recording of the same embodiment, shape (m,), or None.
            batch_size: windows per encoder forward pass (default: the runtime's).

        Raises:
            ModelError: images needed but missing, or a window beyond the audio.
        """
        import torch

        if self.uses_images and frame_at is None:
            raise ModelError("this fusion model needs camera images (it uses a ViT encoder) but "
                             "the bag has no camera stream; use a features model or an "
                             "audio-only fusion model (encoders.vit = null)")
        frames: list[np.ndarray] = []
        if self.uses_images:
            assert frame_at is not None
            missing = []
            for w in windows:
                f = frame_at(w.center_s)
                if f is None:
                    missing.append(w.center_s)
                else:
                    frames.append(f)
            if missing:
                raise ModelError(f"{len(missing)} of {len(windows)} windows have no camera frame "
                                 f"(first at {missing[0]:.2f} s); this fusion model needs one "
                                 "image per window")
        y = np.ascontiguousarray(audio, dtype=np.float32)
        fs = self.config.fusion
        if fs.denoise and noise_ref is not None and len(noise_ref) > 0:
            # The same reference gate as the segmentation's (noisereduce's non-stationary mode,
            # used here before, ignores the reference entirely).
            from contact_viewer.signals.denoise import denoise

            y = denoise(y, round(sr), np.asarray(noise_ref, np.float32), mode="reference")
        out: dict[str, list[npt.NDArray[np.float32]]] = {n: [] for n in self.paths}
        clips: dict[str, list[npt.NDArray[np.float32]]] = {}
        if "ast" in self.paths:
            clips["ast"] = self._audio_windows(resample(y, sr, fs.ast_sample_rate),
                                               fs.ast_sample_rate, windows)
        if "clap" in self.paths:
            clips["clap"] = self._audio_windows(resample(y, sr, fs.clap_sample_rate),
                                                fs.clap_sample_rate, windows)
        models = {n: self._model(n) for n in self.paths}
        step = batch_size or self.runtime.batch_size
        dtype = torch.float16 if self.runtime.half else torch.float32

        def put(x: Any) -> Any:
            return x.to(device=self.device, dtype=dtype)

        with torch.inference_mode():
            for lo in range(0, len(windows), step):
                hi = min(lo + step, len(windows))
                if "ast" in models:
                    x = self._extractors["ast"](clips["ast"][lo:hi],
                                                sampling_rate=fs.ast_sample_rate,
                                                return_tensors="pt")
                    emb = models["ast"](input_values=put(x["input_values"])).pooler_output
                    out["ast"].append(emb.float().cpu().numpy())
                if "clap" in models:
                    mel = self._clap_input(clips["clap"][lo:hi])
                    emb = models["clap"](input_features=put(mel)).audio_embeds
                    out["clap"].append(emb.float().cpu().numpy())
                if "vit" in models:
                    batch = torch.stack([self._image_tensor(f) for f in frames[lo:hi]])
                    out["vit"].append(models["vit"](put(batch)).float().cpu().numpy())
                ENCODER_CALLS.windows += hi - lo
                ENCODER_CALLS.batches += 1
                for observer in list(_OBSERVERS):
                    observer(hi, len(windows))
        dims = self.dims()
        return {n: (np.concatenate(v).astype(np.float32) if v
                    else np.zeros((0, dims[n]), dtype=np.float32)) for n, v in out.items()}

    def _clap_input(self, clips: list[npt.NDArray[np.float32]]) -> Any:
        """CLAP's log-mel batch (B, 1, frames, mels): vectorised, or the extractor itself
        for clips longer than its 10 s (``rand_trunc`` crops those at random)."""
        import torch

        fe = self._extractors["clap"]
        if fe.padding == "repeatpad" and all(0 < len(c) <= fe.nb_max_samples for c in clips):
            return torch.from_numpy(clap_log_mel(clips, fe))
        x = fe(clips, sampling_rate=self.config.fusion.clap_sample_rate,
               truncation="rand_trunc", return_tensors="pt")
        return x["input_features"]

    def _image_tensor(self, frame: np.ndarray) -> Any:
        from PIL import Image

        img = np.asarray(frame)
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        if img.dtype != np.uint8:
            # 16-bit or float frames: scale to 8 bits for the PIL-based transform.
            scale = 255.0 / (65535.0 if img.dtype == np.uint16 else max(float(img.max()), 1e-6))
            img = np.clip(img.astype(np.float32) * scale, 0, 255).astype(np.uint8)
        return self._vit_transform(Image.fromarray(img[:, :, :3]))

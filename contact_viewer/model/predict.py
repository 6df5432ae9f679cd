"""One prediction interface for both model kinds, with an optional on-disk cache."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.base import Embeddings, FrameSource, Model, array_digest, digest
from contact_viewer.model.cache import ModelCache
from contact_viewer.model.features import Signal
from contact_viewer.model.features_model import FeaturesModel
from contact_viewer.segments.windows import Window
from contact_viewer.signals.spectrogram import SampleSource

#: Windows whose length differs from the model's by more than this are refused, seconds.
_WINDOW_TOLERANCE_S = 1e-6


@dataclass(frozen=True)
class Predictions:
    """Per-window output of a model.

    Attributes:
        classes: class order of the probability columns.
        probabilities: shape (n, n_classes) float32, rows sum to 1.
        predicted: shape (n,) int64, argmax class index.
        confidence: shape (n,) float32, the argmax probability.
        from_cache: whether the probabilities came from the cache.
        features: shape (n, d) float32, what the model's head classified for each window
            (its embeddings, every part flattened and joined in name order: the window
            features of a ``features`` model, the encoders' embeddings of a ``fusion``
            one); None when not known (no window).
    """

    classes: tuple[str, ...]
    probabilities: npt.NDArray[np.float32]
    predicted: npt.NDArray[np.int64] = field(init=False)
    confidence: npt.NDArray[np.float32] = field(init=False)
    from_cache: bool = False
    features: npt.NDArray[np.float32] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self.probabilities
        if p.ndim != 2 or p.shape[1] != len(self.classes):
            raise ValueError(f"probabilities have shape {p.shape}, expected (n, "
                             f"{len(self.classes)})")
        pred = p.argmax(axis=1).astype(np.int64) if len(p) else np.zeros(0, np.int64)
        object.__setattr__(self, "predicted", pred)
        object.__setattr__(self, "confidence",
                           p[np.arange(len(p)), pred].astype(np.float32))

    def __len__(self) -> int:
        return len(self.probabilities)

    @property
    def labels(self) -> list[str]:
        """Predicted class names, one per window."""
        return [self.classes[i] for i in self.predicted]


def windows_digest(windows: Sequence[Window]) -> str:
    """Identity of a window list (start and end times, float64)."""
    return digest(np.array([(w.start_s, w.end_s) for w in windows], dtype=np.float64).tobytes())


def input_key(cache_key: Mapping[str, Any], windows: Sequence[Window], sr: float,
              noise_ref: npt.NDArray[np.floating] | None, has_frames: bool) -> dict[str, Any]:
    """The part of a cache key naming the inputs: caller's key, windows, rate, noise reference."""
    return {"input": dict(cache_key), "windows": windows_digest(windows), "n": len(windows),
            "sr": float(sr), "noise_ref": array_digest(noise_ref), "frames": has_frames}


def _check_windows(model: Model, windows: Sequence[Window], n_samples: int, sr: float) -> None:
    expected = model.config.window_s
    for w in windows:
        if abs((w.end_s - w.start_s) - expected) > _WINDOW_TOLERANCE_S:
            raise ModelError(f"model was trained on {expected:g} s windows, got a "
                             f"{w.end_s - w.start_s:g} s window at {w.start_s:.3f} s from "
                             "the audio's first sample",
                             path=model.directory)
    if windows:
        end = max(w.end_s for w in windows)
        if end * sr > n_samples + 0.5:
            raise ModelError(f"a window ends at {end:.3f} s, after the audio "
                             f"({n_samples / sr:.3f} s)")


def predict_windows(
    model: Model,
    audio_mono: Signal,
    sr: float,
    windows: Sequence[Window],
    *,
    frame_at: FrameSource | None = None,
    noise_ref: npt.NDArray[np.floating] | None = None,
    cache_key: Mapping[str, Any] | None = None,
    cache: ModelCache | None = None,
) -> Predictions:
    """Class probabilities for every window.

    Args:
        model: from :func:`~contact_viewer.model.load_model`.
        audio_mono: the bag's audio, shape (n,), mono, at ``sr`` Hz, or a
            :class:`~contact_viewer.signals.spectrogram.SampleSource` of it (a ``features``
            model reads it in blocks; any other model is given it as one array).
        sr: sample rate of ``audio_mono`` and ``noise_ref``, Hz.
        windows: from :func:`~contact_viewer.segments.windows.plan_windows` with the model's
            ``window_s``; times in seconds from the first audio sample.
        frame_at: camera frame at a time in seconds from the first audio sample (H, W, 3
            uint8 RGB) or None when there is none near; None when the bag has no camera.
        noise_ref: a noise-only recording of the same embodiment at ``sr``, or None.
        cache_key: identity of the audio and frames given, normally ``{"bag":
            fingerprint.to_dict()}`` plus anything that changed them (denoising, channel
            choice). With it, predictions (and, for fusion, embeddings) are cached; the model
            id, windows, sample rate and noise reference are added to the key here.
        cache: where to cache (default :class:`ModelCache` at its default directory).

    Returns:
        :class:`Predictions` in window order.

    Raises:
        ModelError: wrong window length, windows beyond the audio, images needed but absent.
    """
    audio = audio_mono if isinstance(audio_mono, SampleSource) else np.asarray(audio_mono)
    if isinstance(audio, np.ndarray) and audio.ndim != 1:
        raise ModelError(f"audio must be mono, shape (n,), got {audio.shape}")
    _check_windows(model, windows, len(audio), sr)
    if model.requires_images and frame_at is None:
        raise ModelError("this model needs camera images (fusion with a ViT encoder) but the "
                         "bag has no camera stream", path=model.directory)
    classes = tuple(model.config.classes)
    if not windows:
        return Predictions(classes, np.zeros((0, len(classes)), dtype=np.float32))

    key = None
    if cache_key is not None:
        cache = cache or ModelCache()
        key = input_key(cache_key, windows, sr, noise_ref, frame_at is not None)
        hit = cache.get("predictions", {**key, "model": model.model_id})
        # An entry from before the features were kept is a miss: computed once more.
        if hit is not None and hit.get("probabilities", np.zeros(0)).shape == (
                len(windows), len(classes)) and len(hit.get("features", ())) == len(windows):
            return Predictions(classes, hit["probabilities"].astype(np.float32), from_cache=True,
                               features=hit["features"].astype(np.float32))

    embeddings = _embeddings(model, audio, sr, windows, frame_at, noise_ref, cache, key)
    probs = model.classify(embeddings)
    features = joined_features(embeddings, len(windows))
    if cache is not None and key is not None:
        cache.put("predictions", {**key, "model": model.model_id},
                  {"probabilities": probs, "features": features})
    return Predictions(classes, probs, features=features)


def joined_features(embeddings: Embeddings, n: int) -> npt.NDArray[np.float32]:
    """Shape (n, d): every part of ``embeddings`` flattened per window and joined in name
    order (what the head saw)."""
    parts = [np.asarray(embeddings[k], dtype=np.float32).reshape(n, -1)
             for k in sorted(embeddings)]
    return np.concatenate(parts, axis=1) if parts else np.zeros((n, 0), np.float32)


def _embeddings(model: Model, audio: Signal, sr: float,
                windows: Sequence[Window], frame_at: FrameSource | None,
                noise_ref: npt.NDArray[np.floating] | None, cache: ModelCache | None,
                key: dict[str, Any] | None) -> Embeddings:
    """The frozen stage, through the cache when the model's embeddings are worth it."""
    use_cache = cache is not None and key is not None and model.cache_embeddings
    if use_cache:
        assert cache is not None and key is not None
        ekey = {**key, "embedder": model.embedding_id}
        hit = cache.get("embeddings", ekey)
        if hit is not None and all(len(v) == len(windows) for v in hit.values()):
            return {k: v.astype(np.float32) for k, v in hit.items()}
    if isinstance(model, FeaturesModel):
        emb = model.embed(audio, sr, windows, frame_at=frame_at, noise_ref=noise_ref)
    else:
        whole = audio.read(0, len(audio)) if isinstance(audio, SampleSource) else audio
        emb = model.embed(whole, sr, windows, frame_at=frame_at, noise_ref=noise_ref)
    if use_cache:
        assert cache is not None and key is not None
        cache.put("embeddings", {**key, "embedder": model.embedding_id}, emb)
    return emb

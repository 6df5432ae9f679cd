"""The ``features`` kind: handcrafted, floor-normalised features and a small MLP.

Weights file tensors: ``linears.{i}.weight`` / ``linears.{i}.bias`` (the MLP) and
``feature_mean`` / ``feature_std`` (shape (D,), the training set's statistics used to
standardise). Prediction is numpy only; torch is needed only to train.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.base import Embeddings, FrameSource, json_digest, mlp_forward, softmax
from contact_viewer.model.config import ModelConfig
from contact_viewer.model.features import Signal, feature_names, window_features
from contact_viewer.segments.windows import Window

#: Standard deviations below this are treated as constant features (not divided by ~0).
MIN_STD = 1e-6


class FeaturesModel:
    """A loaded (or just trained) features model.

    Args:
        config: its config (kind ``features``).
        weights: the tensors listed in the module docstring, as float32 numpy arrays.
        directory: where it was loaded from, or None.
        model_id: hash of config + weights file (see :func:`load_model`).
    """

    cache_embeddings = False  # features cost ~ms: recomputing beats a disk round trip

    def __init__(self, config: ModelConfig, weights: Mapping[str, npt.NDArray[np.float32]], *,
                 directory: Path | None = None, model_id: str = "") -> None:
        self.config = config
        self.directory = directory
        self._model_id = model_id
        self.n_layers = len(config.hidden) + 1
        d = len(feature_names(config))
        expected: dict[str, tuple[int, ...]] = {"feature_mean": (d,), "feature_std": (d,)}
        sizes = [d, *config.hidden, len(config.classes)]
        for i in range(self.n_layers):
            expected[f"linears.{i}.weight"] = (sizes[i + 1], sizes[i])
            expected[f"linears.{i}.bias"] = (sizes[i + 1],)
        for name, shape in expected.items():
            if name not in weights:
                raise ModelError(f"weights lack tensor {name!r}", path=directory)
            if tuple(weights[name].shape) != shape:
                raise ModelError(f"tensor {name!r} has shape {tuple(weights[name].shape)}, the "
                                 f"config implies {shape}", path=directory)
        self.weights = {k: np.asarray(weights[k], dtype=np.float32) for k in expected}
        self.mean = self.weights["feature_mean"]
        self.std = np.maximum(self.weights["feature_std"], MIN_STD)

    @property
    def model_id(self) -> str:
        return self._model_id

    @property
    def requires_images(self) -> bool:
        return self.config.features.image_stats

    @property
    def embedding_id(self) -> str:
        return json_digest({"features": self.config.to_dict()["features"],
                            "sample_rate": self.config.sample_rate})

    def embed(self, audio: Signal, sr: float, windows: Sequence[Window], *,
              frame_at: FrameSource | None = None,
              noise_ref: npt.NDArray[np.floating] | None = None) -> Embeddings:
        """{"features": (n, D) float32} raw (unstandardised) window features."""
        return {"features": window_features(audio, sr, windows, config=self.config,
                                            noise_ref=noise_ref, frame_at=frame_at)}

    def classify(self, embeddings: Embeddings) -> npt.NDArray[np.float32]:
        x = (embeddings["features"] - self.mean) / self.std
        return softmax(mlp_forward(self.weights, x.astype(np.float32), self.n_layers))

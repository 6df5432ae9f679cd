"""A ``features`` model that predicts one class for every window, saved the way training
saves one (config.json and model.safetensors, no torch): zero weights, so its output is
the softmax of the last layer's bias whatever the audio, and every window's confidence is
the same."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from contact_viewer.model import ModelConfig
from contact_viewer.model.features import feature_names


def constant_features_model(directory: Path, predicts: str, *, confidence_logit: float = 3.0
                            ) -> Path:
    """Save in ``directory`` a features model that always predicts ``predicts`` (its logit
    ``confidence_logit`` above the other classes'); returns the directory."""
    from safetensors.numpy import save_file

    cfg = ModelConfig(kind="features", hidden=(4,))
    assert predicts in cfg.classes, (predicts, cfg.classes)
    d = len(feature_names(cfg))
    sizes = [d, *cfg.hidden, len(cfg.classes)]
    tensors = {"feature_mean": np.zeros(d, np.float32), "feature_std": np.ones(d, np.float32)}
    for i in range(len(sizes) - 1):
        tensors[f"linears.{i}.weight"] = np.zeros((sizes[i + 1], sizes[i]), np.float32)
        tensors[f"linears.{i}.bias"] = np.zeros(sizes[i + 1], np.float32)
    last = f"linears.{len(sizes) - 2}.bias"
    tensors[last][cfg.classes.index(predicts)] = confidence_logit
    cfg.save(directory)
    save_file(tensors, str(directory / "model.safetensors"))
    return directory

"""The model pass: window features or frozen-encoder embeddings, a trained head, metrics.

Two kinds share one interface (:func:`load_model`, :func:`predict_windows`,
:func:`train_model`):

- ``features``: handcrafted audio features normalised against each bag's noise floor and a
  small MLP; predicting needs numpy, scipy (the MFCCs' DCT), soxr (resampling) and
  safetensors (the weights), all core dependencies; torch only to train.
- ``fusion``: the paper's frozen AST + CLAP + ViT-B/16 embeddings fused by a small
  transformer; needs torch, transformers and timm (the ``model`` extra), and local encoder
  checkpoints.

Importing this package is cheap: its names are imported at first use (``contact_viewer.lazy``:
``view`` imports ``model.device`` without the rest), and torch, transformers and timm load
only when a fusion model is used or a model is trained.
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.model.base import Model
    from contact_viewer.model.cache import ModelCache, default_cache_dir
    from contact_viewer.model.config import (
        EncoderRefs,
        FeatureSettings,
        FusionSettings,
        ModelConfig,
    )
    from contact_viewer.model.loading import load_model
    from contact_viewer.model.metrics import (
        BinaryMetrics,
        ClassificationMetrics,
        classification_metrics,
        confusion_matrix,
        metrics_from_confusion,
        per_trial_table,
    )
    from contact_viewer.model.predict import Predictions, predict_windows
    from contact_viewer.model.train import BagExamples, TrainResult, train_model
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.model.base": ("Model",),
        "contact_viewer.model.cache": ("ModelCache", "default_cache_dir"),
        "contact_viewer.model.config": ("EncoderRefs", "FeatureSettings", "FusionSettings",
                                        "ModelConfig"),
        "contact_viewer.model.loading": ("load_model",),
        "contact_viewer.model.metrics": ("BinaryMetrics", "ClassificationMetrics",
                                         "classification_metrics", "confusion_matrix",
                                         "metrics_from_confusion", "per_trial_table"),
        "contact_viewer.model.predict": ("Predictions", "predict_windows"),
        "contact_viewer.model.train": ("BagExamples", "TrainResult", "train_model"),
    })

__all__ = [
    "BagExamples",
    "BinaryMetrics",
    "ClassificationMetrics",
    "EncoderRefs",
    "FeatureSettings",
    "FusionSettings",
    "Model",
    "ModelCache",
    "ModelConfig",
    "Predictions",
    "TrainResult",
    "classification_metrics",
    "confusion_matrix",
    "default_cache_dir",
    "load_model",
    "metrics_from_confusion",
    "per_trial_table",
    "predict_windows",
    "train_model",
]

"""The paper's ``fusion`` kind: the frozen encoders' embeddings (:mod:`.encoders`) fused by a
small trained transformer.

Each embedding is projected to a ``d_model`` token (sizes read from the loaded encoders'
configs, never constants), learned positional embeddings are added, a TransformerEncoder
fuses them, the tokens are mean-pooled and an MLP head gives the logits
(:class:`~.heads.FusionHead`). Only the head is trained; the encoders stay frozen, so their
embeddings are computed once and cached. torch is imported inside the methods that need it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.base import Embeddings, FrameSource
from contact_viewer.model.config import ModelConfig
from contact_viewer.model.encoders import FusionEncoders
from contact_viewer.segments.windows import Window


class FusionModel:
    """A loaded fusion model: frozen encoders + trained :class:`~.heads.FusionHead`.

    Args:
        config: config of kind ``fusion`` with ``fusion.input_dims`` filled in.
        encoders: the frozen encoders.
        head_state: the head's state dict (numpy or torch tensors).
        directory: where it was loaded from.
        model_id: hash of config + weights file.
    """

    cache_embeddings = True

    def __init__(self, config: ModelConfig, encoders: FusionEncoders,
                 head_state: Mapping[str, Any], *, directory: Path | None = None,
                 model_id: str = "") -> None:
        import torch

        from contact_viewer.model.heads import FusionHead, token_groups

        self.config = config
        self.encoders = encoders
        self.directory = directory
        self._model_id = model_id
        dims = config.fusion.input_dims
        if set(dims) != set(encoders.names):
            raise ModelError(f"the head was trained on embeddings of {sorted(dims)} but the "
                             f"config names encoders {sorted(encoders.names)}", path=directory)
        f = config.fusion
        self.head = FusionHead(dims, token_groups(encoders.names, f.tokens), len(config.classes),
                               d_model=f.d_model, n_layers=f.n_layers, n_heads=f.n_heads,
                               ff_dim=f.ff_dim, dropout=f.dropout)
        state = {k: torch.as_tensor(np.asarray(v)) for k, v in head_state.items()}
        try:
            self.head.load_state_dict(state, strict=True)
        except RuntimeError as err:
            raise ModelError(f"weights do not fit the fusion head the config describes: {err}",
                             path=directory) from err
        self.head.eval()
        self._dims_checked = False

    @property
    def model_id(self) -> str:
        return self._model_id

    @property
    def embedding_id(self) -> str:
        return self.encoders.embedding_id

    @property
    def requires_images(self) -> bool:
        """True when the model uses ViT: it cannot run on a bag without a camera."""
        return self.encoders.uses_images

    def check_dims(self) -> None:
        """ModelError when the encoders give other sizes than the head was trained on."""
        if self._dims_checked:
            return
        actual = self.encoders.dims()
        for name, dim in self.config.fusion.input_dims.items():
            if actual[name] != dim:
                raise ModelError(f"{name.upper()} encoder gives {actual[name]}-d embeddings, this "
                                 f"model was trained on {dim}-d ones",
                                 path=self.encoders.paths[name])
        self._dims_checked = True

    def embed(self, audio: npt.NDArray[np.floating], sr: float, windows: Sequence[Window], *,
              frame_at: FrameSource | None = None,
              noise_ref: npt.NDArray[np.floating] | None = None) -> Embeddings:
        self.check_dims()
        return self.encoders.embed(audio, sr, windows, frame_at=frame_at, noise_ref=noise_ref)

    def classify(self, embeddings: Embeddings) -> npt.NDArray[np.float32]:
        import torch

        missing = sorted(set(self.config.fusion.input_dims) - set(embeddings))
        if missing:
            raise ModelError(f"embeddings lack {missing}")
        with torch.inference_mode():
            logits = self.head({n: torch.from_numpy(np.ascontiguousarray(embeddings[n]))
                                for n in self.config.fusion.input_dims})
            probs = torch.softmax(logits.float(), dim=1).numpy()
        return probs.astype(np.float32)

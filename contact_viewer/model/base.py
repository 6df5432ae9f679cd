"""What both model kinds share: the interface :func:`predict_windows` uses, and hashing."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.config import ModelConfig
from contact_viewer.segments.windows import Window

FrameSource = Callable[[float], np.ndarray | None]
Embeddings = dict[str, npt.NDArray[np.float32]]


class Model(Protocol):
    """A loaded model, of either kind.

    Prediction runs in two stages so the expensive one can be cached: :meth:`embed` (frozen:
    handcrafted features, or the AST / CLAP / ViT embeddings) and :meth:`classify` (the
    trained head).
    """

    config: ModelConfig
    directory: Path | None

    @property
    def model_id(self) -> str:
        """Hash of the config and the weights file: changes whenever predictions could."""
        ...

    @property
    def embedding_id(self) -> str:
        """Hash of everything the :meth:`embed` stage depends on (not the head's weights)."""
        ...

    #: Whether embeddings are worth caching on disk (expensive to recompute).
    cache_embeddings: bool

    @property
    def requires_images(self) -> bool:
        """True when the model cannot run without camera frames."""
        ...

    def embed(self, audio: npt.NDArray[np.floating], sr: float, windows: Sequence[Window], *,
              frame_at: FrameSource | None, noise_ref: npt.NDArray[np.floating] | None,
              ) -> Embeddings:
        """Per-window inputs of the head: {name: (n_windows, dim) float32}."""
        ...

    def classify(self, embeddings: Embeddings) -> npt.NDArray[np.float32]:
        """Probabilities (n_windows, n_classes) float32, rows summing to 1."""
        ...


def digest(*parts: bytes | str, size: int = 16) -> str:
    """Hex BLAKE2b of the parts (strings UTF-8 encoded), each length-prefixed."""
    h = hashlib.blake2b(digest_size=size)
    for p in parts:
        b = p.encode() if isinstance(p, str) else p
        h.update(len(b).to_bytes(8, "little"))
        h.update(b)
    return h.hexdigest()


def json_digest(obj: object) -> str:
    """Digest of a JSON-serialisable object in canonical form (sorted keys)."""
    return digest(json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str))


def array_digest(a: npt.NDArray[Any] | None) -> str | None:
    """Digest of an array's dtype, shape and bytes (None for None)."""
    if a is None:
        return None
    c = np.ascontiguousarray(a)
    return digest(str(c.dtype), str(c.shape), c.tobytes())


def sampled_tree_digest(path: Path, *, sample: int = 1 << 16) -> str:
    """Cheap identity of an encoder file or directory: every file's name, size and sampled bytes.

    Full hashes of 300 MB encoders would cost ~0.3 s per load; head and tail samples still
    change with any re-download or retraining.
    """
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    parts: list[bytes | str] = []
    for f in files:
        size = f.stat().st_size
        with f.open("rb") as fh:
            head = fh.read(sample)
            fh.seek(max(0, size - sample))
            tail = fh.read(sample)
        parts += [str(f.relative_to(path)) if f != path else f.name, str(size), head, tail]
    return digest(*parts)


def mlp_forward(weights: Mapping[str, npt.NDArray[np.float32]], x: npt.NDArray[np.float32],
                n_layers: int) -> npt.NDArray[np.float32]:
    """Numpy twin of ``heads.MLPHead.forward`` in eval mode: logits (B, n_classes)."""
    h = x.astype(np.float32)
    for i in range(n_layers):
        h = h @ weights[f"linears.{i}.weight"].T + weights[f"linears.{i}.bias"]
        if i < n_layers - 1:
            h = np.maximum(h, 0.0)
    return h


def softmax(logits: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
    """Row-wise softmax, float32, numerically stable."""
    z = logits - logits.max(axis=1, keepdims=True)
    e = np.exp(z)
    out: npt.NDArray[np.float32] = (e / e.sum(axis=1, keepdims=True)).astype(np.float32)
    return out


#: What each model task imports, beyond the core dependencies.
_EXTRA_MODULES = {"training": ("torch",), "the fusion model": ("torch", "transformers", "timm")}


def require_model_extra(task: str) -> None:
    """Raise ModelError naming the extra to install when ``task``'s libraries are missing.

    ``task`` is ``"training"`` or ``"the fusion model"``. Checked with ``find_spec``, so
    nothing heavy is imported here.
    """
    import importlib.util

    missing = [m for m in _EXTRA_MODULES[task] if importlib.util.find_spec(m) is None]
    if missing:
        raise ModelError(f"{task} needs {', '.join(missing)}, which is not installed: "
                         "install the model extra, pip install -e '.[model]' "
                         "(or pip install 'contact-viewer[model]')")

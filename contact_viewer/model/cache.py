"""On-disk cache of embeddings and predictions (safetensors files, no pickle).

An entry is keyed by a JSON-able dict (bag fingerprint, model or embedding id, window
settings, sample rate, noise reference digest); its canonical JSON is hashed into the file
name, and stored in the file's metadata too, so a hash collision or a hand-copied file is
detected instead of trusted. Files are written to a temporary name and renamed, so a crash
never leaves a half-written entry behind.

Location: ``$CONTACT_VIEWER_CACHE`` if set, else ``~/.cache/contact-viewer``; overridable per
:class:`ModelCache`. Deleting the directory is always safe.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import OutputError
from contact_viewer.fsio import atomic_write_file
from contact_viewer.model.base import digest

ENV_VAR = "CONTACT_VIEWER_CACHE"
#: Bumped when the meaning of cached arrays changes; old entries are then never hit.
CACHE_VERSION = 1


def default_cache_dir() -> Path:
    """``$CONTACT_VIEWER_CACHE`` or ``~/.cache/contact-viewer``."""
    env = os.environ.get(ENV_VAR)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "contact-viewer"


def canonical_key(key: Mapping[str, Any]) -> str:
    """Canonical JSON of a key (sorted keys, no spaces)."""
    return json.dumps({"cache_version": CACHE_VERSION, **key}, sort_keys=True,
                      separators=(",", ":"), default=str)


class ModelCache:
    """A directory of cached arrays, one safetensors file per entry.

    Args:
        directory: cache root (default :func:`default_cache_dir`); created on first write.
    """

    def __init__(self, directory: Path | str | None = None) -> None:
        self.directory = Path(directory) if directory is not None else default_cache_dir()

    def path_for(self, kind: str, key: Mapping[str, Any]) -> Path:
        """File of an entry: ``<dir>/<kind>/<hash[:2]>/<hash>.safetensors``."""
        h = digest(canonical_key(key), size=20)
        return self.directory / kind / h[:2] / f"{h}.safetensors"

    def get(self, kind: str, key: Mapping[str, Any]) -> dict[str, npt.NDArray[Any]] | None:
        """The arrays stored under ``key``, or None (missing, unreadable or another key)."""
        from safetensors import safe_open

        path = self.path_for(kind, key)
        if not path.is_file():
            return None
        try:
            with safe_open(str(path), framework="numpy") as f:
                meta = f.metadata() or {}
                if meta.get("key") != canonical_key(key):
                    return None
                return {name: f.get_tensor(name) for name in f.keys()}  # noqa: SIM118
        except Exception:  # a damaged entry is a miss, never a crash
            return None

    def put(self, kind: str, key: Mapping[str, Any],
            arrays: Mapping[str, npt.NDArray[Any]]) -> Path | None:
        """Store ``arrays`` under ``key``; returns the file, or None when it cannot be written.

        A read-only or full cache directory only costs the speed-up, so failures are
        swallowed.
        """
        from safetensors.numpy import save_file

        path = self.path_for(kind, key)

        def write(tmp: Path) -> None:
            save_file({k: np.ascontiguousarray(v) for k, v in arrays.items()}, str(tmp),
                      metadata={"key": canonical_key(key)})

        try:
            return atomic_write_file(path, write)
        except OutputError:
            return None

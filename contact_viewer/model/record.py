"""``training.json``: the record ``contact-viewer train`` leaves in a model directory (its
settings, the augmentation, every bag with its fingerprint and side), and how ``evaluate``
reads it back."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from contact_viewer.errors import ModelError
from contact_viewer.fsio import atomic_write_text

#: ``contact-viewer train``'s record of a run in the model directory: the window rule, the
#: split grouping and every bag with its fingerprint, group and side (``train``/``val``).
TRAINING_FILE = "training.json"
#: The metrics tables ``contact-viewer train`` printed, in the model directory.
TABLES_FILE = "metrics.txt"


def write_training_record(model_dir: Path | str, record: Mapping[str, Any]) -> Path:
    """Write ``record`` (see :func:`training_record`) as the model directory's
    ``training.json`` (atomically); returns its path. Raises OutputError naming it."""
    return atomic_write_text(Path(model_dir) / TRAINING_FILE,
                             json.dumps(record, indent=2) + "\n")


def read_training_record(model_dir: Path | str) -> dict[str, Any] | None:
    """The model directory's ``training.json``, or None when it has none.

    Raises:
        ModelError: the file exists but is not a JSON object (a check that silently did not
            run would be worse than a clear failure).
    """
    path = Path(model_dir) / TRAINING_FILE
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ModelError(f"cannot be read: {err}", path=path) from err
    if not isinstance(record, dict) or not isinstance(record.get("bags", []), list):
        raise ModelError("is not a training record (a JSON object with a bags list)", path=path)
    return record


def trained_on(record: Mapping[str, Any], size: int, sha: str) -> dict[str, Any] | None:
    """The entry of the bag with this fingerprint that a training run used (its ``split``
    is ``train`` or ``val``), or None. Bags listed without a side gave no labelled window."""
    for entry in record.get("bags", []):
        fp = entry.get("fingerprint") if isinstance(entry, dict) else None
        if (isinstance(fp, dict) and fp.get("size") == size and fp.get("blake2b_sampled") == sha
                and entry.get("split") in ("train", "val")):
            return dict(entry)
    return None

"""An evaluation folder's errors, for the dataset page: every window predicted wrong.

``contact-viewer evaluate --out DIR`` writes ``predictions.csv`` (one row per window: ``bag``
(the bag's file or folder name), ``t_start_s``, ``t_end_s`` (seconds from the bag's first
message), ``truth`` (empty when unlabelled), ``prediction``, ``confidence`` (0-1), then one
``p_<class>`` column per class) and ``report.json``. An error is a labelled window whose
prediction is not its truth.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from contact_viewer.errors import ConfigError

#: The files of an evaluation folder this page reads (``model.report`` writes them).
PREDICTIONS_FILE = "predictions.csv"
REPORT_FILE = "report.json"
_COLUMNS = ("bag", "t_start_s", "t_end_s", "truth", "prediction", "confidence")


@dataclass(frozen=True)
class WindowError:
    """One window predicted wrong.

    Attributes:
        bag: the bag's file or folder name (as ``predictions.csv`` names it).
        start_s, end_s: the window, seconds from the bag's first message.
        truth, prediction: classes.
        confidence: the prediction's probability, 0-1.
    """

    bag: str
    start_s: float
    end_s: float
    truth: str
    prediction: str
    confidence: float

    @property
    def kind(self) -> str:
        """``truth -> prediction``."""
        return f"{self.truth} -> {self.prediction}"

    def to_json(self) -> dict[str, Any]:
        return {"bag": self.bag, "start_s": self.start_s, "end_s": self.end_s,
                "truth": self.truth, "prediction": self.prediction,
                "confidence": self.confidence, "kind": self.kind}


@dataclass(frozen=True)
class Evaluation:
    """The errors of an evaluation folder, most confident first.

    Attributes:
        folder: the folder.
        errors: every error, most confident first.
        windows: labelled windows per bag name (to say "3 of 40 wrong").
        model: the model's title from ``report.json`` (empty when it has none).
    """

    folder: Path
    errors: tuple[WindowError, ...]
    windows: dict[str, int]
    model: str = ""

    def errors_by_bag(self) -> dict[str, int]:
        return dict(Counter(e.bag for e in self.errors))


def read_evaluation(folder: Path) -> Evaluation:
    """Read ``folder``'s ``predictions.csv`` (and the model's name from ``report.json``).

    Raises:
        ConfigError: the folder or its predictions.csv is missing, or a row is malformed
            (the message names the file and the line).
    """
    folder = Path(folder)
    path = folder / PREDICTIONS_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {PREDICTIONS_FILE} (write one with contact-viewer "
                          "evaluate ... --out DIR)")
    errors: list[WindowError] = []
    windows: Counter[str] = Counter()
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in _COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise ConfigError(f"{path}: missing column(s) {', '.join(missing)}")
            for line, row in enumerate(reader, start=2):
                if not row.get("truth"):
                    continue
                try:
                    error = WindowError(row["bag"], float(row["t_start_s"]),
                                        float(row["t_end_s"]), row["truth"], row["prediction"],
                                        float(row["confidence"]))
                except (TypeError, ValueError) as err:
                    raise ConfigError(f"{path}: line {line}: {err}") from err
                if not all(math.isfinite(x) for x in (error.start_s, error.end_s,
                                                       error.confidence)):
                    raise ConfigError(f"{path}: line {line}: a time or confidence is not finite")
                windows[error.bag] += 1
                if error.truth != error.prediction:
                    errors.append(error)
    except OSError as err:
        raise ConfigError(f"{path}: cannot be read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text ({err.reason})") from err
    errors.sort(key=lambda e: (-e.confidence, e.bag, e.start_s))
    return Evaluation(folder, tuple(errors), dict(windows), _model_title(folder / REPORT_FILE))


def _model_title(path: Path) -> str:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    model = data.get("model") if isinstance(data, dict) else None
    if isinstance(model, dict):
        for key in ("title", "name", "kind"):
            if isinstance(model.get(key), str):
                return str(model[key])
    return ""

"""An evaluation folder's errors, for the dataset page: every window predicted wrong.

``contact-viewer evaluate --out DIR`` writes ``predictions.csv`` (one row per window: ``bag``
(the bag's file or folder name), ``t_start_s``, ``t_end_s`` (seconds from the bag's first
message), ``truth`` (empty when unlabelled), ``prediction``, ``confidence`` (0-1), then one
``p_<class>`` column per class) and ``report.json``. An error is a labelled window whose
prediction is not its truth. :func:`read_trial` reads one trial's windows back and
:func:`trial_predictions` makes them the model pass's ``BagPredictions`` of the opened bag, so
the viewer's prediction and error lanes are logged from the file (no model runs).
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ConfigError

if TYPE_CHECKING:
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.session.bag_session import BagSession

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
    errors: list[WindowError] = []
    windows: Counter[str] = Counter()
    for _, _, window in _windows(folder):
        if not window.truth:
            continue
        windows[window.bag] += 1
        if window.truth != window.prediction:
            errors.append(window)
    errors.sort(key=lambda e: (-e.confidence, e.bag, e.start_s))
    return Evaluation(folder, tuple(errors), dict(windows), _model_title(folder / REPORT_FILE))


@dataclass(frozen=True)
class TrialWindows:
    """Every window of one trial in ``predictions.csv``, labelled or not, in file order.

    Attributes:
        bag: the bag's file or folder name.
        classes: the probability columns' classes (``p_<class>``, in column order).
        start_s, end_s: the windows, seconds from the bag's first message, shape (n,).
        truth: each window's truth, None when unlabelled.
        probabilities: shape (n, len(classes)), float32.
    """

    bag: str
    classes: tuple[str, ...]
    start_s: npt.NDArray[np.float64]
    end_s: npt.NDArray[np.float64]
    truth: tuple[str | None, ...]
    probabilities: npt.NDArray[np.float32]

    def __len__(self) -> int:
        return len(self.truth)


def read_trial(folder: Path, bag: str) -> TrialWindows | None:
    """The windows of trial ``bag`` (a bag's file or folder name) in ``folder``'s
    ``predictions.csv``, or None when it has none.

    Raises:
        ConfigError: as :func:`read_evaluation`, or a row without its probabilities.
    """
    folder = Path(folder)
    path = folder / PREDICTIONS_FILE
    classes: tuple[str, ...] = ()
    starts: list[float] = []
    ends: list[float] = []
    truth: list[str | None] = []
    probs: list[list[float]] = []
    for line, row, window in _windows(folder):
        if window.bag != bag:
            continue
        classes = tuple(c[2:] for c in row if c and c.startswith("p_"))
        if not classes:
            raise ConfigError(f"{path}: no p_<class> column (the windows' probabilities)")
        try:
            probs.append([float(row["p_" + c]) for c in classes])
        except (TypeError, ValueError) as err:
            raise ConfigError(f"{path}: line {line}: {err}") from err
        starts.append(window.start_s)
        ends.append(window.end_s)
        truth.append(window.truth or None)
    if not truth:
        return None
    p = np.asarray(probs, np.float32)
    if not np.isfinite(p).all():
        raise ConfigError(f"{path}: a probability of {bag} is not finite")
    return TrialWindows(bag, classes, np.asarray(starts, np.float64),
                        np.asarray(ends, np.float64), tuple(truth), p)


def _windows(folder: Path) -> Iterator[tuple[int, dict[str, str], WindowError]]:
    """(line, row, the row as a window) for every row of ``folder``'s predictions.csv (truth
    empty when unlabelled)."""
    path = folder / PREDICTIONS_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: no {PREDICTIONS_FILE} (write one with contact-viewer "
                          "evaluate ... --out DIR)")
    try:
        with path.open(encoding="utf-8", newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in _COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise ConfigError(f"{path}: missing column(s) {', '.join(missing)}")
            for line, row in enumerate(reader, start=2):
                try:
                    window = WindowError(row["bag"], float(row["t_start_s"]),
                                         float(row["t_end_s"]), row["truth"] or "",
                                         row["prediction"], float(row["confidence"]))
                except (TypeError, ValueError) as err:
                    raise ConfigError(f"{path}: line {line}: {err}") from err
                if not all(math.isfinite(x) for x in (window.start_s, window.end_s,
                                                       window.confidence)):
                    raise ConfigError(f"{path}: line {line}: a time or confidence is not finite")
                yield line, row, window
    except OSError as err:
        raise ConfigError(f"{path}: cannot be read: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text ({err.reason})") from err


def trial_predictions(trial: TrialWindows, session: BagSession) -> BagPredictions:
    """``trial``'s windows as the model pass gives them for ``session``'s bag (its timebase:
    seconds from the first audio sample), for ``viewer.predictions.log_predictions``; no
    model runs. Truth and probabilities are the file's."""
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.model.predict import Predictions
    from contact_viewer.segments.windows import Window

    tb = session.timebase
    a = tb.s_to_audio_s(trial.start_s)
    b = tb.s_to_audio_s(trial.end_s)
    windows = [Window(i, float(x), float(y), float(x + y) / 2, t, None)
               for i, (x, y, t) in enumerate(zip(a, b, trial.truth, strict=True))]
    return BagPredictions(session.path, windows, list(trial.truth),
                          Predictions(trial.classes, trial.probabilities), tb, "given")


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

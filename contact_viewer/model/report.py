"""An evaluation report: metrics in the paper's layout, per-trial rows, files and pictures.

Built from the :class:`~contact_viewer.model.bagpass.BagPredictions` of several bags (one
trial each). No Rerun here (``viewer.predictions`` logs the report); the confusion-matrix
picture is ``model.confusion`` (numpy and PIL). Every text names the model
(:func:`model_title`) and marks the confusion matrices' error cells (off the diagonal, at
least one window): ``*`` after the count in plain text, bold in Markdown, outlined in the
picture, and listed most windows first.

Tables (plain text, fixed width):

- Table I (multiclass): macro F1, precision and recall, averaged as scikit-learn's
  ``classification_report`` does by default: over the classes present in the truth or the
  prediction (the title names them and the absent ones); then per class precision, recall,
  F1 and support with sklearn's ``accuracy``, ``macro avg`` and ``weighted avg`` rows (the
  weighted one by true support);
- Table II (binary): contact (leaf, twig or trunk; the positive class) against no contact
  (ambient);
- the confusion matrices (window counts, rows truth, columns prediction; error cells
  marked);
- one row per trial and a pooled ``ALL`` row.

Files (``model.report_files.write_report``): ``predictions.csv`` (``bag,t_start_s,t_end_s,truth,
prediction,confidence,p_<class>...``; times in seconds from the bag's first message, truth
empty when unlabeled), ``report.json``, ``report.md`` (what to look at first, then the
tables: ``model.summary``), ``confusion.png``, ``confusion_binary.png`` and
``window_map.csv`` (``model.window_map``).

Figures a class absent from the truth leaves meaningless (binary precision without an ambient
window, a class's recall without a true window) read ``undefined (why)`` in every text and
are null in ``report.json``'s ``tables``; ``notes`` says so in words.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from contact_viewer.model.bagpass import BagPredictions
from contact_viewer.model.confusion import confusion_picture as confusion_picture
from contact_viewer.model.confusion import error_cells, error_list
from contact_viewer.model.metrics import (
    ClassificationMetrics,
    absence_notes,
    metrics_from_confusion,
    per_trial_table,
)
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE
from contact_viewer.units import span_text

if TYPE_CHECKING:
    from contact_viewer.model.base import Model
    from contact_viewer.model.config import ModelConfig
    from contact_viewer.model.window_map import WindowMap

PREDICTIONS_FILE = "predictions.csv"
REPORT_FILE = "report.json"
TABLES_FILE = "report.md"
CONFUSION_FILE = "confusion.png"
BINARY_CONFUSION_FILE = "confusion_binary.png"
MAP_FILE = "window_map.csv"

#: How many of the most confident errors a report lists.
TOP_ERRORS = 10


def trial_name(result: BagPredictions) -> str:
    """The trial's name in tables: the bag's file or folder name."""
    return result.bag.name


def modality_name(config: ModelConfig) -> str:
    """How the paper's tables name a model: ``Audio-only features``, ``Audio-image DualAudio``."""
    if config.kind == "features":
        return "Audio-image features" if config.features.image_stats else "Audio-only features"
    named = config.encoders.named()
    audio = [n.upper() for n in ("ast", "clap") if n in named]
    if "vit" in named and not audio:
        return "Image-only ViT"
    audio_name = "DualAudio" if len(audio) == 2 else audio[0]
    return f"Audio-image {audio_name}" if "vit" in named else f"Audio-only {audio_name}"


def pooled_metrics(results: Sequence[BagPredictions], classes: Sequence[str]
                   ) -> ClassificationMetrics:
    """Metrics of every labelled window of every trial together."""
    total = np.zeros((len(classes), len(classes)), dtype=np.int64)
    unlabeled = 0
    for r in results:
        m = r.metrics()
        total += m.confusion
        unlabeled += m.n_unlabeled
    return metrics_from_confusion(total, classes, ambient=AMBIENT, n_unlabeled=unlabeled)


def summary_row(m: ClassificationMetrics) -> dict[str, float]:
    """The paper's columns: F1, precision and recall, multiclass (macro over the classes
    present in truth or prediction, sklearn's default) and binary (contact positive)."""
    return {"f1": m.macro_f1, "precision": m.macro_precision, "recall": m.macro_recall,
            "binary_f1": m.binary.f1, "binary_precision": m.binary.precision,
            "binary_recall": m.binary.recall}


@dataclass
class EvaluationReport:
    """Everything ``contact-viewer evaluate`` prints, writes and shows.

    Attributes:
        model: model description (directory, kind, id, classes, window and stride).
        results: one per trial (bag), in the order evaluated.
        metrics: pooled over every labelled window.
        per_trial: rows of :func:`~contact_viewer.model.per_trial_table` (``ALL`` last).
        failed: bags that could not be evaluated: ``{"bag", "error"}``.
        window_rule: the rule that gave the truth (``majority`` or ``inside``).
        training: what the model directory's ``training.json`` says (its file, window
            rule, grouping), or None without one.
        seen_in_training: bag path -> the side (``train`` / ``val``) of the training run
            whose bag had the same fingerprint: those trials are no test of the model.
    """

    model: dict[str, Any]
    results: list[BagPredictions]
    metrics: ClassificationMetrics
    per_trial: list[dict[str, Any]]
    failed: list[dict[str, str]] = field(default_factory=list)
    window_rule: str = DEFAULT_WINDOW_RULE
    training: dict[str, Any] | None = None
    seen_in_training: dict[str, str] = field(default_factory=dict)

    @property
    def classes(self) -> tuple[str, ...]:
        return self.metrics.classes

    def trials_by_errors(self) -> list[dict[str, Any]]:
        """Trials, most misclassified windows first (ties: by name)."""
        rows: list[dict[str, Any]] = []
        for r in self.results:
            m = r.metrics()
            errors = int(r.errors().sum())
            rows.append({"trial": trial_name(r), "errors": errors, "n": m.n,
                         "error_rate": errors / m.n if m.n else 0.0,
                         "macro_f1": m.macro_f1, "truth_source": r.truth_source})
        return sorted(rows, key=lambda row: (-row["errors"], row["trial"]))

    def confident_errors(self, k: int = TOP_ERRORS) -> list[dict[str, Any]]:
        """The ``k`` misclassified windows with the highest confidence, with bag and time."""
        rows: list[dict[str, Any]] = []
        for r in self.results:
            conf = r.predictions.confidence
            pred = r.predicted
            for i in np.flatnonzero(r.errors()).tolist():
                start_s, end_s = r.span_s(i)
                t_s = r.timebase.audio_s_to_s(r.windows[i].center_s)
                rows.append({"trial": trial_name(r), "bag": str(r.bag), "t_start_s": start_s,
                             "t_end_s": end_s, "t_center_s": t_s, "truth": r.truth[i],
                             "prediction": pred[i], "confidence": float(conf[i]),
                             "command": open_command(r.bag, self.model.get("directory"),
                                                     t_s)})
        rows.sort(key=lambda row: (-row["confidence"], row["trial"], row["t_start_s"]))
        return rows[:k]

    @functools.cached_property
    def window_map(self) -> WindowMap | None:
        """The windows on the first two principal components of their features (None when
        no trial kept them; see ``model.window_map``)."""
        from contact_viewer.model.window_map import window_map

        return window_map(self.results)

    @property
    def notes(self) -> list[str]:
        """What the figures cannot say (``metrics.absence_notes``), and training's own
        warnings about thin classes (``training.json``)."""
        notes = absence_notes(self.metrics)
        if self.training is not None:
            notes += [f"training: {w}" for w in self.training.get("class_warnings", [])]
        return notes

    def to_dict(self) -> dict[str, Any]:
        """The ``report.json`` document."""
        m = self.metrics
        b = m.binary
        return {
            "model": self.model,
            "classes": list(self.classes),
            "window_rule": self.window_rule,
            "training": self.training,
            "n_trials": len(self.results),
            "n_windows": sum(len(r) for r in self.results),
            "tables": {"multiclass": {"f1": m.macro_f1, "precision": m.macro_precision,
                                      "recall": m.macro_recall, "average": "macro",
                                      "averaged_classes": list(m.present_classes),
                                      "weighted_f1": m.weighted_f1,
                                      "weighted_precision": m.weighted_precision,
                                      "weighted_recall": m.weighted_recall,
                                      "accuracy": m.accuracy},
                       "binary": {"positive": "contact",
                                  **{k: None if k in b.undefined else getattr(b, k)
                                     for k in ("f1", "precision", "recall")},
                                  "undefined": {k: b.undefined_reason(k) for k in b.undefined},
                                  "support": b.support}},
            "notes": self.notes,
            "window_map": None if self.window_map is None else {
                "file": MAP_FILE, "method": "pca", "explained": list(self.window_map.explained),
                "n_features": self.window_map.n_features, "n_windows": len(self.window_map)},
            "metrics": self.metrics.to_dict(),
            "confusion_errors": error_list(m.confusion, m.classes),
            "per_trial": self.per_trial,
            "trials_by_errors": self.trials_by_errors(),
            "most_confident_errors": self.confident_errors(),
            "trials": [{"trial": trial_name(r), "bag": str(r.bag), "windows": len(r),
                        "truth_source": r.truth_source,
                        "label_file": str(r.label_file) if r.label_file else None,
                        "noise_ref": str(r.noise_ref) if r.noise_ref else None,
                        "fingerprint": r.fingerprint.to_dict() if r.fingerprint else None,
                        "seen_in_training": self.seen_in_training.get(str(r.bag)),
                        "from_cache": r.from_cache} for r in self.results],
            "failed": self.failed,
        }


def describe_model(model: Model, *, stride_s: float | None = None) -> dict[str, Any]:
    """The ``model`` block of a report."""
    cfg = model.config
    return {"name": model.directory.name if model.directory else None,
            "directory": str(model.directory) if model.directory else None, "kind": cfg.kind,
            "modality": modality_name(cfg), "model_id": model.model_id,
            "classes": list(cfg.classes), "window_s": cfg.window_s,
            "stride_s": stride_s if stride_s is not None else cfg.stride_s}


def model_title(model: dict[str, Any]) -> str:
    """How every summary names a model (``model`` from :func:`describe_model`): its
    directory's name, kind, modality and the first 12 digits of its id, e.g. ``features
    (features, Audio-only features, id 3f2a9c01b7de)``."""
    name = model.get("name") or "model"
    details = [str(model[k]) for k in ("kind", "modality") if model.get(k)]
    if model.get("model_id"):
        details.append(f"id {str(model['model_id'])[:12]}")
    return f"{name} ({', '.join(details)})" if details else str(name)


def build_report(results: Sequence[BagPredictions], model: dict[str, Any], *,
                 failed: Sequence[dict[str, str]] = (),
                 training: dict[str, Any] | None = None,
                 seen_in_training: dict[str, str] | None = None) -> EvaluationReport:
    """Pool the trials' windows into one report (``model`` from :func:`describe_model`).

    ``training`` and ``seen_in_training``: see :class:`EvaluationReport`.
    """
    classes = tuple(model["classes"])
    trials = {trial_name(r): (r.truth, r.predicted) for r in results}
    if len(trials) != len(results):  # two bags of one name: keep both rows apart
        trials = {f"{trial_name(r)} [{i}]": (r.truth, r.predicted) for i, r in enumerate(results)}
    rules = sorted({r.window_rule for r in results})
    return EvaluationReport(model=model, results=list(results),
                            metrics=pooled_metrics(results, classes),
                            per_trial=per_trial_table(trials, classes, ambient=AMBIENT),
                            failed=list(failed), window_rule="+".join(rules) or DEFAULT_WINDOW_RULE,
                            training=training, seen_in_training=dict(seen_in_training or {}))


# -- text tables --------------------------------------------------------------------------------


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]], *, first_width: int = 0
           ) -> str:
    def cell(v: object) -> str:
        return f"{v:.2f}" if isinstance(v, float) else str(v)

    cells = [[cell(v) for v in row] for row in rows]
    widths = [max([len(h), *(len(r[i]) for r in cells)]) for i, h in enumerate(header)]
    widths[0] = max(widths[0], first_width)
    # Text columns are left-aligned, numbers right-aligned (by the first row's types).
    left = [i == 0 or (bool(rows) and isinstance(rows[0][i], str)) for i in range(len(header))]
    lines = ["  ".join(h.ljust(w) if left[i] else h.rjust(w)
                       for i, (h, w) in enumerate(zip(header, widths, strict=True))).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(v.ljust(w) if left[i] else v.rjust(w)
                               for i, (v, w) in enumerate(zip(r, widths, strict=True))).rstrip())
    return "\n".join(lines)


def metrics_tables(m: ClassificationMetrics, *, name: str) -> str:
    """Tables I and II of the paper for one model (``name`` its row), per-class rows with
    scikit-learn's accuracy / macro / weighted rows, and both confusion matrices (counts).

    Averages run over the classes present in truth or prediction (sklearn's default); the
    titles say which, so a figure is never read as covering classes it does not.
    """
    s = summary_row(m)
    over = m.averages_over()
    per_class = [[c if m.present[i] else f"{c} (absent)", *class_figures(m, i),
                  int(m.support[i])] for i, c in enumerate(m.classes)]
    n = int(m.support.sum())
    parts = [
        f"Table I: multiclass classification (macro average over {over} present in truth "
        f"or prediction, scikit-learn's default; {m.n} windows)",
        _table(["Modality", "F-1", "Precision", "Recall"],
               [[name, s["f1"], s["precision"], s["recall"]]]),
        "",
        "Table II: binary classification (contact = leaf, twig or trunk, the positive class, "
        f"vs no contact; {m.binary.support} contact windows)",
        _table(["Modality", "F-1", "Precision", "Recall"],
               [[name, *(m.binary.shown(k) for k in ("f1", "precision", "recall"))]]),
        "",
        f"Per class (as scikit-learn's classification_report; averages over {over})",
        _table(["Class", "Precision", "Recall", "F-1", "Support"],
               [*per_class,
                ["accuracy", "", "", m.accuracy, n],
                ["macro avg", m.macro_precision, m.macro_recall, m.macro_f1, n],
                ["weighted avg", m.weighted_precision, m.weighted_recall, m.weighted_f1, n]]),
        "",
        confusion_text(m.confusion, m.classes, title="Confusion matrix (rows truth, columns "
                                                     "prediction; windows)"),
        "",
        confusion_text(m.binary.confusion, ("contact", "no_contact"),
                       title="Binary confusion matrix (windows)"),
    ]
    if m.n_unlabeled:
        parts.append(f"\n{m.n_unlabeled} unlabeled windows were predicted but not counted")
    return "\n".join(parts)


def class_figures(m: ClassificationMetrics, i: int) -> list[str]:
    """Class ``i``'s precision, recall and F-1 as tables show them: ``undefined`` where the
    class was never predicted (precision) or has no true window (recall; F-1 with it)."""
    p = "undefined" if m.precision_undefined[i] else f"{m.precision[i]:.2f}"
    r = "undefined" if m.recall_undefined[i] else f"{m.recall[i]:.2f}"
    f = "undefined" if m.recall_undefined[i] or m.precision_undefined[i] else f"{m.f1[i]:.2f}"
    return [p, r, f]


def open_command(bag: Path | str, model_dir: str | Path | None, t_s: float) -> str:
    """The shell command opening ``bag`` with the model's lanes at ``t_s`` seconds from its
    first message: ``contact-viewer BAG --model DIR --at T`` (shell-quoted)."""
    import shlex

    words = ["contact-viewer", str(bag)]
    if model_dir is not None:
        words += ["--model", str(model_dir)]
    return shlex.join([*words, "--at", f"{t_s:.3f}"])


def confusion_text(confusion: npt.NDArray[np.int64], classes: Sequence[str], *, title: str
                   ) -> str:
    """A confusion matrix as a text table, each error cell's count followed by ``*``."""
    wrong = error_cells(confusion)
    rows = [[f"true {c}", *(f"{int(v)}{'*' if wrong[i, j] else ' '}"
                            for j, v in enumerate(confusion[i]))] for i, c in enumerate(classes)]
    header = ["", *(f"{c} " for c in classes)]
    widths = [max(len(r[k]) for r in [header, *rows]) for k in range(len(header))]
    lines = ["  ".join(v.ljust(w) if k == 0 else v.rjust(w)
                       for k, (v, w) in enumerate(zip(r, widths, strict=True))).rstrip()
             for r in [header, ["-" * (w - (k > 0)) + " " * (k > 0) for k, w in
                                enumerate(widths)], *rows]]
    note = " (* an error cell: truth != prediction)" if wrong.any() else ""
    return title + note + "\n" + "\n".join(lines)


def per_trial_text(rows: Sequence[dict[str, Any]]) -> str:
    """The per-trial table (``ALL`` last)."""
    return ("Per trial (macro and weighted F-1 over the classes in each trial's truth or "
            "prediction; binary F-1: contact positive)\n" + _table(
        ["Trial", "Windows", "Unlabeled", "Accuracy", "Macro F-1", "Weighted F-1",
         "Binary F-1", "Truth classes"],
        [[r["trial"], r["n"], r["n_unlabeled"], r["accuracy"], r["macro_f1"],
          r["weighted_f1"], r["binary_f1"], ",".join(r["truth_classes"])] for r in rows]))


def report_text(report: EvaluationReport) -> str:
    """Every table of a report, as printed by ``contact-viewer evaluate``."""
    name = report.model.get("modality", report.model.get("kind", "model"))
    parts = [f"Model: {model_title(report.model)}",
             f"Window rule: {report.window_rule} (which windows have a truth)", "",
             metrics_tables(report.metrics, name=name), "", per_trial_text(report.per_trial)]
    parts[3:3] = [f"note: {n}" for n in report.notes] + ([""] if report.notes else [])
    errors = report.confident_errors()
    if errors:
        parts += ["", "Most confident errors (the commands after the table open each one)", _table(
            ["Trial", "Time (s)", "Truth", "Prediction", "Confidence"],
            [[e["trial"], span_text(e['t_start_s'], e['t_end_s'], unit=""), e["truth"],
              e["prediction"], e["confidence"]] for e in errors])]
        parts += [f"  {e['command']}" for e in errors]
    for bag, side in sorted(report.seen_in_training.items()):
        parts.append(f"seen in training: {bag} was a {side} bag of this model (its figures "
                     "are no test)")
    for f in report.failed:
        parts.append(f"not evaluated: {f['bag']}: {f['error']}")
    return "\n".join(parts)


# -- files ----------------------------------------------------------------------------------------

#: Every file ``write_report`` writes (``evaluate`` refuses to replace them without
#: ``--overwrite``).
REPORT_FILES: tuple[str, ...] = (PREDICTIONS_FILE, REPORT_FILE, TABLES_FILE, CONFUSION_FILE,
                                 BINARY_CONFUSION_FILE, MAP_FILE)

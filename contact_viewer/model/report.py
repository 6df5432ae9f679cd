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

Files (:func:`write_report`): ``predictions.csv`` (``bag,t_start_s,t_end_s,truth,
prediction,confidence,p_<class>...``; times in seconds from the bag's first message, truth
empty when unlabeled), ``report.json``, ``report.md`` (the tables), ``confusion.png`` and
``confusion_binary.png``.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.fsio import atomic_write_bytes
from contact_viewer.model.bagpass import BagPredictions
from contact_viewer.model.confusion import confusion_picture as confusion_picture
from contact_viewer.model.confusion import error_cells, error_list
from contact_viewer.model.metrics import (
    ClassificationMetrics,
    metrics_from_confusion,
    per_trial_table,
)
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE
from contact_viewer.units import span_text

PREDICTIONS_FILE = "predictions.csv"
REPORT_FILE = "report.json"
TABLES_FILE = "report.md"
CONFUSION_FILE = "confusion.png"
BINARY_CONFUSION_FILE = "confusion_binary.png"

#: How many of the most confident errors a report lists.
TOP_ERRORS = 10


def trial_name(result: BagPredictions) -> str:
    """The trial's name in tables: the bag's file or folder name."""
    return result.bag.name


def modality_name(config: Any) -> str:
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
                rows.append({"trial": trial_name(r), "t_start_s": start_s, "t_end_s": end_s,
                             "t_center_s": r.timebase.audio_s_to_s(r.windows[i].center_s),
                             "truth": r.truth[i], "prediction": pred[i],
                             "confidence": float(conf[i])})
        rows.sort(key=lambda row: (-row["confidence"], row["trial"], row["t_start_s"]))
        return rows[:k]

    def to_dict(self) -> dict[str, Any]:
        """The ``report.json`` document."""
        m = self.metrics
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
                       "binary": {"positive": "contact", "f1": m.binary.f1,
                                  "precision": m.binary.precision,
                                  "recall": m.binary.recall, "support": m.binary.support}},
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


def describe_model(model: Any, *, stride_s: float | None = None) -> dict[str, Any]:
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
    def cell(v: Any) -> str:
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
    per_class = [[c if m.present[i] else f"{c} (absent)", float(m.precision[i]),
                  float(m.recall[i]), float(m.f1[i]), int(m.support[i])]
                 for i, c in enumerate(m.classes)]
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
               [[name, m.binary.f1, m.binary.precision, m.binary.recall]]),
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
    errors = report.confident_errors()
    if errors:
        parts += ["", "Most confident errors", _table(
            ["Trial", "Time (s)", "Truth", "Prediction", "Confidence"],
            [[e["trial"], span_text(e['t_start_s'], e['t_end_s'], unit=""), e["truth"],
              e["prediction"], e["confidence"]] for e in errors])]
    for bag, side in sorted(report.seen_in_training.items()):
        parts.append(f"seen in training: {bag} was a {side} bag of this model (its figures "
                     "are no test)")
    for f in report.failed:
        parts.append(f"not evaluated: {f['bag']}: {f['error']}")
    return "\n".join(parts)


def summary_markdown(report: EvaluationReport) -> str:
    """The summary recording's document: the tables, trials ranked by errors, top errors."""
    m = report.metrics
    s = summary_row(m)
    name = report.model.get("modality", "model")
    over = m.averages_over()
    n = int(m.support.sum())
    lines = [f"# Evaluation of {model_title(report.model)}", "",
             f"Model `{report.model.get('directory')}` ({report.model.get('kind')}, "
             f"{report.model.get('window_s')} s windows every {report.model.get('stride_s')} s), "
             f"{len(report.results)} trials, {m.n} labelled windows (window rule "
             f"`{report.window_rule}`).", ""]
    for bag, side in sorted(report.seen_in_training.items()):
        lines.append(f"**Seen in training:** `{bag}` was a {side} bag of this model: its "
                     "figures are no test of the model.")
    if report.seen_in_training:
        lines.append("")
    lines += [f"## Table I: multiclass (macro over {over}, scikit-learn's default)", "",
              "| Modality | F-1 | Precision | Recall |",
              "|---|---:|---:|---:|", f"| {name} | {s['f1']:.2f} | {s['precision']:.2f} | "
                                       f"{s['recall']:.2f} |", "",
              "## Table II: binary (contact, the positive class, vs no contact)", "",
              "| Modality | F-1 | Precision | Recall |", "|---|---:|---:|---:|",
              f"| {name} | {m.binary.f1:.2f} | {m.binary.precision:.2f} | "
              f"{m.binary.recall:.2f} |", "", f"## Per class (averages over {over})", "",
              "| Class | Precision | Recall | F-1 | Support |", "|---|---:|---:|---:|---:|"]
    for i, c in enumerate(m.classes):
        label = c if m.present[i] else f"{c} (absent)"
        lines.append(f"| {label} | {m.precision[i]:.2f} | {m.recall[i]:.2f} | {m.f1[i]:.2f} | "
                     f"{int(m.support[i])} |")
    lines += [f"| accuracy | | | {m.accuracy:.2f} | {n} |",
              f"| macro avg | {m.macro_precision:.2f} | {m.macro_recall:.2f} | "
              f"{m.macro_f1:.2f} | {n} |",
              f"| weighted avg | {m.weighted_precision:.2f} | {m.weighted_recall:.2f} | "
              f"{m.weighted_f1:.2f} | {n} |"]
    lines += confusion_markdown(m.confusion, m.classes)
    lines += ["", "## Trials ranked by errors", "",
              "| Trial | Errors | Windows | Error rate | Macro F-1 (its classes) | Truth from |",
              "|---|---:|---:|---:|---:|---|"]
    for r in report.trials_by_errors():
        lines.append(f"| {r['trial']} | {r['errors']} | {r['n']} | {r['error_rate']:.2f} | "
                     f"{r['macro_f1']:.2f} | {r['truth_source']} |")
    errors = report.confident_errors()
    lines += ["", "## Most confident errors", ""]
    if errors:
        lines += ["| Trial | Time (s) | Truth -> prediction | Confidence |", "|---|---|---|---:|"]
        for e in errors:
            lines.append(f"| {e['trial']} | {span_text(e['t_start_s'], e['t_end_s'], unit='')} | "
                         f"{e['truth']} -> {e['prediction']} | {e['confidence']:.2f} |")
        lines.append("\nOpen the trial's recording and go to that time (its `/events` log "
                     "holds one entry per error; clicking it moves the time cursor there).")
    else:
        lines.append("None.")
    for f in report.failed:
        lines.append(f"\n**Not evaluated:** `{f['bag']}`: {f['error']}")
    return "\n".join(lines) + "\n"


def confusion_markdown(confusion: npt.NDArray[np.int64], classes: Sequence[str]) -> list[str]:
    """The confusion matrix as Markdown lines, error cells in bold, then the errors most
    windows first."""
    wrong = error_cells(confusion)
    lines = ["", "## Confusion matrix (rows truth, columns prediction; windows; errors in "
                 "bold)", "", "| truth / prediction | " + " | ".join(classes) + " |",
             "|---|" + "---:|" * len(classes)]
    lines += [f"| {c} | " + " | ".join(f"**{int(v)}**" if wrong[i, j] else str(int(v))
                                       for j, v in enumerate(confusion[i])) + " |"
              for i, c in enumerate(classes)]
    errors = error_list(confusion, classes)
    lines += ["", "## Errors by kind", ""]
    if not errors:
        return [*lines, "None: every labelled window was predicted right."]
    lines += ["| Truth -> prediction | Windows | Share of the truth's windows |",
              "|---|---:|---:|"]
    return lines + [f"| {e['truth']} -> {e['prediction']} | **{e['windows']}** | "
                    f"{100 * e['share']:.1f} % |" for e in errors]


# -- files ----------------------------------------------------------------------------------------


def prediction_rows(results: Sequence[BagPredictions]) -> list[dict[str, Any]]:
    """One dict per window of every trial, in the ``predictions.csv`` column order."""
    rows = []
    for r in results:
        probs = r.predictions.probabilities
        pred = r.predicted
        conf = r.predictions.confidence
        for i in range(len(r.windows)):
            start_s, end_s = r.span_s(i)
            row: dict[str, Any] = {
                "bag": trial_name(r), "t_start_s": round(start_s, 6),
                "t_end_s": round(end_s, 6), "truth": r.truth[i] or "",
                "prediction": pred[i], "confidence": round(float(conf[i]), 6)}
            for j, c in enumerate(r.classes):
                row[f"p_{c}"] = round(float(probs[i, j]), 6)
            rows.append(row)
    return rows


def predictions_columns(classes: Sequence[str]) -> list[str]:
    return ["bag", "t_start_s", "t_end_s", "truth", "prediction", "confidence",
            *(f"p_{c}" for c in classes)]


#: Every file ``write_report`` writes (``evaluate`` refuses to replace them without
#: ``--overwrite``).
REPORT_FILES: tuple[str, ...] = (PREDICTIONS_FILE, REPORT_FILE, TABLES_FILE, CONFUSION_FILE,
                                 BINARY_CONFUSION_FILE)


def write_report(out_dir: Path, report: EvaluationReport) -> list[Path]:
    """Write the report's files into ``out_dir`` (created; each file replaced atomically)."""
    import io

    from PIL import Image

    out_dir = Path(out_dir)
    written = []
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=predictions_columns(report.classes),
                            lineterminator="\n")
    writer.writeheader()
    writer.writerows(prediction_rows(report.results))
    for name, data in (
        (PREDICTIONS_FILE, buf.getvalue().encode()),
        (REPORT_FILE, (json.dumps(report.to_dict(), indent=2) + "\n").encode()),
        (TABLES_FILE, summary_markdown(report).encode()),
    ):
        atomic_write_bytes(out_dir / name, data)
        written.append(out_dir / name)
    m = report.metrics
    for name, picture in (
        (CONFUSION_FILE, confusion_picture(m.confusion, m.classes, title="confusion (windows)")),
        (BINARY_CONFUSION_FILE, confusion_picture(m.binary.confusion, ("contact", "no_contact"),
                                                  title="binary confusion (windows)")),
    ):
        png = io.BytesIO()
        Image.fromarray(picture).save(png, format="PNG")
        atomic_write_bytes(out_dir / name, png.getvalue())
        written.append(out_dir / name)
    return written

"""Classification metrics in pure numpy: confusion matrix, per-class P/R/F1, averages, binary.

The figures are those of scikit-learn's ``classification_report`` (what the paper's tables
come from) with its defaults: the averages run over the classes **present** in the truth or
the prediction (sklearn takes its labels from the data), ``macro`` unweighted and
``weighted`` by each class's true support. A class of the model that neither occurs nor is
predicted is listed with zeros and left out of both averages, so a perfect trial of one
contact class and ambient has macro F1 1.0, not 0.5. scikit-learn itself is never imported
(a test compares against it).

Conventions: rows of a confusion matrix are the truth, columns the prediction. A class with no
true window has an undefined recall, and one never predicted an undefined precision; both are
reported as 0 with a flag (as scikit-learn's ``zero_division=0``), never NaN, so a JSON file
of metrics always parses and averages stay finite.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.classes import AMBIENT, CLASSES

Label = str | int | np.integer | None


def _ratio(num: npt.NDArray[np.float64], den: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    out = np.zeros_like(num, dtype=np.float64)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _to_indices(labels: Sequence[Label] | npt.NDArray[Any], classes: Sequence[str],
                what: str) -> npt.NDArray[np.int64]:
    """Class names or indices to indices; None (unlabeled) becomes -1."""
    lookup = {c: i for i, c in enumerate(classes)}
    out = np.empty(len(labels), dtype=np.int64)
    for k, label in enumerate(labels):
        if label is None:
            out[k] = -1
        elif isinstance(label, str):
            if label not in lookup:
                raise ValueError(f"{what} label {label!r} is not one of {', '.join(classes)}")
            out[k] = lookup[label]
        else:
            i = int(label)
            if not 0 <= i < len(classes):
                raise ValueError(f"{what} index {i} is outside 0..{len(classes) - 1}")
            out[k] = i
    return out


def confusion_matrix(truth: Sequence[Label] | npt.NDArray[Any],
                     predicted: Sequence[Label] | npt.NDArray[Any],
                     classes: Sequence[str] = CLASSES) -> npt.NDArray[np.int64]:
    """Counts, shape (C, C): ``[i, j]`` = windows of true class i predicted as j.

    Windows whose truth is None are left out (unlabeled). Labels may be names or indices.
    """
    if len(truth) != len(predicted):
        raise ValueError(f"{len(truth)} truths but {len(predicted)} predictions")
    t = _to_indices(truth, classes, "true")
    p = _to_indices(predicted, classes, "predicted")
    keep = t >= 0
    if np.any(p[keep] < 0):
        raise ValueError("a labelled window has no prediction (None)")
    c = len(classes)
    return np.bincount(t[keep] * c + p[keep], minlength=c * c).reshape(c, c).astype(np.int64)


@dataclass(frozen=True)
class BinaryMetrics:
    """Contact (positive: any class but ambient) versus no contact.

    Attributes:
        confusion: shape (2, 2), rows truth, columns prediction, order (contact, no contact).
        precision, recall, f1: of the contact class, the positive one (0 with a flag when
            undefined); sklearn's ``pos_label="contact"``.
        undefined: names of the quantities that mean nothing here: a zero denominator, or
            (``precision`` and ``f1``) a truth without one no-contact window, where no
            window can be a false positive and precision is 1 whatever the model does.
            The numbers stay sklearn's; texts show these as undefined
            (:meth:`undefined_reason`).
    """

    confusion: npt.NDArray[np.int64]
    precision: float
    recall: float
    f1: float
    undefined: tuple[str, ...]

    @property
    def support(self) -> int:
        """True contact windows."""
        return int(self.confusion[0].sum())

    @property
    def support_no_contact(self) -> int:
        """True no-contact (ambient) windows."""
        return int(self.confusion[1].sum())

    def undefined_reason(self, name: str) -> str | None:
        """Why ``precision``, ``recall`` or ``f1`` is undefined (``no ambient window in the
        truth``), or None when it is defined."""
        if name not in self.undefined:
            return None
        if name == "recall" or (name == "f1" and self.support == 0):
            return "no contact window in the truth"
        if self.support_no_contact == 0 and self.support > 0:
            return "no ambient window in the truth"
        return "no window predicted as contact" if name == "precision" else \
            "precision and recall are both 0"

    def shown(self, name: str) -> str:
        """A figure as tables show it: ``0.83``, or ``undefined (no ambient window in the
        truth)``."""
        reason = self.undefined_reason(name)
        return f"{getattr(self, name):.2f}" if reason is None else f"undefined ({reason})"

    def to_dict(self) -> dict[str, Any]:
        return {"confusion": self.confusion.tolist(), "order": ["contact", "no_contact"],
                "positive": "contact", "precision": self.precision, "recall": self.recall,
                "f1": self.f1, "support": self.support,
                "support_no_contact": self.support_no_contact,
                "undefined": list(self.undefined),
                "undefined_reasons": {n: self.undefined_reason(n) for n in self.undefined}}


@dataclass(frozen=True)
class ClassificationMetrics:
    """Everything computed from one confusion matrix.

    Attributes:
        classes: class order of every per-class array.
        confusion: shape (C, C) counts, rows truth, columns prediction.
        precision, recall, f1: shape (C,), 0 where undefined.
        support: shape (C,), true windows per class.
        precision_undefined: shape (C,) bool, the class was never predicted.
        recall_undefined: shape (C,) bool, the class has no true window.
        present: shape (C,) bool, the class occurs in truth or prediction: the classes the
            averages run over (sklearn's labels from the data).
        macro_precision, macro_recall, macro_f1: unweighted means over the present
            classes (sklearn's ``macro avg``; 0 without any).
        weighted_precision, weighted_recall, weighted_f1: means over the present classes
            weighted by true support (sklearn's ``weighted avg``; 0 without support).
        accuracy: fraction of labelled windows predicted right (0 with none).
        binary: contact / no-contact metrics.
        n: labelled windows counted.
        n_unlabeled: windows left out because their truth was None.
    """

    classes: tuple[str, ...]
    confusion: npt.NDArray[np.int64]
    precision: npt.NDArray[np.float64]
    recall: npt.NDArray[np.float64]
    f1: npt.NDArray[np.float64]
    support: npt.NDArray[np.int64]
    precision_undefined: npt.NDArray[np.bool_]
    recall_undefined: npt.NDArray[np.bool_]
    present: npt.NDArray[np.bool_]
    macro_precision: float
    macro_recall: float
    macro_f1: float
    weighted_precision: float
    weighted_recall: float
    weighted_f1: float
    accuracy: float
    binary: BinaryMetrics
    n: int
    n_unlabeled: int = 0

    @property
    def present_classes(self) -> tuple[str, ...]:
        """The classes the averages run over (in truth or prediction), in class order."""
        return tuple(c for c, p in zip(self.classes, self.present, strict=True) if p)

    @property
    def absent_classes(self) -> tuple[str, ...]:
        """The model's classes neither in truth nor predicted (left out of the averages)."""
        return tuple(c for c, p in zip(self.classes, self.present, strict=True) if not p)

    def averages_over(self) -> str:
        """What the averages run over, for table titles: ``3 of 4 classes (trunk absent)``."""
        text = f"{int(self.present.sum())} of {len(self.classes)} classes"
        if self.absent_classes:
            text += f" ({', '.join(self.absent_classes)} absent)"
        return text

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (plain floats, ints and lists).

        ``per_class``, ``macro_avg``, ``weighted_avg`` and ``accuracy`` hold the numbers of
        scikit-learn's ``classification_report(output_dict=True)`` (``f1`` for its
        ``f1-score``); ``per_class[c]["present"]`` says which classes it would list.
        """
        per_class = {
            c: {"precision": float(self.precision[i]), "recall": float(self.recall[i]),
                "f1": float(self.f1[i]), "support": int(self.support[i]),
                "present": bool(self.present[i]),
                "precision_undefined": bool(self.precision_undefined[i]),
                "recall_undefined": bool(self.recall_undefined[i])}
            for i, c in enumerate(self.classes)
        }
        support = int(self.support.sum())
        return {"classes": list(self.classes), "confusion": self.confusion.tolist(),
                "per_class": per_class,
                "averages_over": list(self.present_classes),
                "macro_avg": {"precision": self.macro_precision, "recall": self.macro_recall,
                              "f1": self.macro_f1, "support": support},
                "weighted_avg": {"precision": self.weighted_precision,
                                 "recall": self.weighted_recall, "f1": self.weighted_f1,
                                 "support": support},
                "macro_f1": self.macro_f1, "weighted_f1": self.weighted_f1,
                "accuracy": self.accuracy, "binary": self.binary.to_dict(), "n": self.n,
                "n_unlabeled": self.n_unlabeled}


def metrics_from_confusion(confusion: npt.ArrayLike, classes: Sequence[str] = CLASSES, *,
                           ambient: str = AMBIENT, n_unlabeled: int = 0) -> ClassificationMetrics:
    """Metrics of a (C, C) confusion matrix (rows truth, columns prediction).

    ``ambient`` names the no-contact class for the binary figures; when it is not among
    ``classes`` every window counts as contact.
    """
    cm = np.asarray(confusion, dtype=np.int64)
    c = len(classes)
    if cm.shape != (c, c):
        raise ValueError(f"confusion matrix has shape {cm.shape}, expected ({c}, {c})")
    tp = np.diag(cm).astype(np.float64)
    predicted = cm.sum(axis=0).astype(np.float64)
    support = cm.sum(axis=1)
    precision = _ratio(tp, predicted)
    recall = _ratio(tp, support.astype(np.float64))
    f1 = _ratio(2 * precision * recall, precision + recall)
    present = (support > 0) | (predicted > 0)
    n = int(cm.sum())

    def macro(values: npt.NDArray[np.float64]) -> float:
        return float(values[present].mean()) if present.any() else 0.0

    def weighted(values: npt.NDArray[np.float64]) -> float:
        return float(np.sum(values * support) / n) if n else 0.0

    contact = np.array([cls != ambient for cls in classes])
    b = np.array([[cm[np.ix_(contact, contact)].sum(), cm[np.ix_(contact, ~contact)].sum()],
                  [cm[np.ix_(~contact, contact)].sum(), cm[np.ix_(~contact, ~contact)].sum()]],
                 dtype=np.int64)
    undefined = []
    b_pred, b_true = b[0, 0] + b[1, 0], b[0, 0] + b[0, 1]
    if b_pred == 0:
        undefined.append("precision")
    if b_true == 0:
        undefined.append("recall")
    bp = b[0, 0] / b_pred if b_pred else 0.0
    br = b[0, 0] / b_true if b_true else 0.0
    bf = 2 * bp * br / (bp + br) if bp + br > 0 else 0.0
    if b[1].sum() == 0 and b_true > 0 and b_pred > 0:
        undefined.append("precision")  # no negative in the truth: no false positive possible
    if (bp + br == 0 or "precision" in undefined) and undefined:
        undefined.append("f1")

    return ClassificationMetrics(
        classes=tuple(classes),
        confusion=cm,
        precision=precision,
        recall=recall,
        f1=f1,
        support=support,
        precision_undefined=predicted == 0,
        recall_undefined=support == 0,
        present=present,
        macro_precision=macro(precision),
        macro_recall=macro(recall),
        macro_f1=macro(f1),
        weighted_precision=weighted(precision),
        weighted_recall=weighted(recall),
        weighted_f1=weighted(f1),
        accuracy=float(tp.sum() / n) if n else 0.0,
        binary=BinaryMetrics(b, float(bp), float(br), float(bf), tuple(undefined)),
        n=n,
        n_unlabeled=n_unlabeled,
    )


def absence_notes(m: ClassificationMetrics) -> list[str]:
    """What the figures of ``m`` cannot say because a class is absent from the truth, one
    sentence each: ``no ambient window in the truth (91 windows unlabelled): binary
    precision and F-1 are undefined, not 1.00``; ``no trunk window in the truth: its recall
    is undefined`` (its precision still counts windows wrongly predicted trunk)."""
    notes = []
    unlabelled = f" ({m.n_unlabeled} windows unlabelled)" if m.n_unlabeled else ""
    b = m.binary
    if "precision" in b.undefined and b.support_no_contact == 0 and b.support > 0:
        notes.append(f"no ambient window in the truth{unlabelled}: binary precision and F-1 "
                     "are undefined, not 1.00 (no window can be a false contact)")
    for i, c in enumerate(m.classes):
        if m.support[i] == 0 and m.n:
            predicted = int(m.confusion[:, i].sum())
            tail = (f"; {predicted} windows were predicted {c}, all wrong" if predicted
                    else "")
            notes.append(f"no {c} window in the truth{unlabelled}: its recall is "
                         f"undefined{tail}")
    return notes


def classification_metrics(truth: Sequence[Label] | npt.NDArray[Any],
                           predicted: Sequence[Label] | npt.NDArray[Any],
                           classes: Sequence[str] = CLASSES, *,
                           ambient: str = AMBIENT) -> ClassificationMetrics:
    """Metrics of per-window truths and predictions (names or indices; None truth skipped)."""
    cm = confusion_matrix(truth, predicted, classes)
    n_unlabeled = sum(1 for t in truth if t is None)
    return metrics_from_confusion(cm, classes, ambient=ambient, n_unlabeled=n_unlabeled)


def per_trial_table(
    trials: Mapping[str, tuple[Sequence[Label], Sequence[Label]]],
    classes: Sequence[str] = CLASSES,
    *,
    ambient: str = AMBIENT,
) -> list[dict[str, Any]]:
    """One row per trial (bag) plus a final ``ALL`` row pooling every window.

    Args:
        trials: trial name -> (truths, predictions) of its windows.

    Returns:
        Rows with ``trial``, ``n``, ``n_unlabeled``, ``accuracy``, ``macro_f1`` and
        ``weighted_f1`` (over the classes present in the trial's truth or prediction),
        ``binary_f1`` (contact positive), ``truth_classes`` (classes present in truth) and
        ``averaged_classes`` (those the averages ran over).
    """
    rows: list[dict[str, Any]] = []
    total = np.zeros((len(classes), len(classes)), dtype=np.int64)
    total_unlabeled = 0

    def row(name: str, m: ClassificationMetrics) -> dict[str, Any]:
        return {"trial": name, "n": m.n, "n_unlabeled": m.n_unlabeled,
                "accuracy": m.accuracy, "macro_f1": m.macro_f1, "weighted_f1": m.weighted_f1,
                "binary_f1": m.binary.f1,
                "truth_classes": [c for c, s in zip(m.classes, m.support, strict=True) if s],
                "averaged_classes": list(m.present_classes)}

    for name, (truth, predicted) in trials.items():
        m = classification_metrics(truth, predicted, classes, ambient=ambient)
        total += m.confusion
        total_unlabeled += m.n_unlabeled
        rows.append(row(name, m))
    rows.append(row("ALL", metrics_from_confusion(total, classes, ambient=ambient,
                                                  n_unlabeled=total_unlabeled)))
    return rows

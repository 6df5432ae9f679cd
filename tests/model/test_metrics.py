"""Metrics against hand-computed confusion matrices, including empty classes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from contact_viewer.model.metrics import (
    classification_metrics,
    confusion_matrix,
    metrics_from_confusion,
    per_trial_table,
)

CLASSES = ("leaf", "twig", "trunk", "ambient")


def test_confusion_matrix_rows_are_truth() -> None:
    truth = ["leaf", "leaf", "twig", "ambient", None, "ambient"]
    pred = ["leaf", "twig", "twig", "leaf", "trunk", "ambient"]
    cm = confusion_matrix(truth, pred, CLASSES)
    expected = np.zeros((4, 4), dtype=np.int64)
    expected[0, 0] = 1
    expected[0, 1] = 1
    expected[1, 1] = 1
    expected[3, 0] = 1
    expected[3, 3] = 1
    np.testing.assert_array_equal(cm, expected)
    # Indices work as well as names.
    np.testing.assert_array_equal(confusion_matrix([0, 0, 1, 3, None, 3], [0, 1, 1, 0, 2, 3]),
                                  expected)


def test_hand_computed_metrics() -> None:
    #           pred: leaf twig trunk ambient
    cm = np.array([[8, 1, 0, 1],     # leaf    (10)
                   [2, 5, 1, 2],     # twig    (10)
                   [0, 0, 9, 1],     # trunk   (10)
                   [1, 0, 0, 19]])   # ambient (20)
    m = metrics_from_confusion(cm, CLASSES)
    np.testing.assert_allclose(m.precision, [8 / 11, 5 / 6, 9 / 10, 19 / 23])
    np.testing.assert_allclose(m.recall, [0.8, 0.5, 0.9, 0.95])
    f1 = 2 * m.precision * m.recall / (m.precision + m.recall)
    np.testing.assert_allclose(m.f1, f1)
    assert m.macro_f1 == pytest.approx(f1.mean())
    assert m.macro_precision == pytest.approx(np.mean([8 / 11, 5 / 6, 9 / 10, 19 / 23]))
    assert m.macro_recall == pytest.approx((0.8 + 0.5 + 0.9 + 0.95) / 4)
    # Weighted by true support 10, 10, 10, 20 of 50.
    assert m.weighted_f1 == pytest.approx(float(np.dot(f1, [10, 10, 10, 20]) / 50))
    assert m.weighted_recall == pytest.approx(41 / 50)  # = accuracy, as always
    assert m.accuracy == pytest.approx(41 / 50)
    # Binary: contact = leaf + twig + trunk. TP = 26 (contact rows/cols minus their 4 ambient
    # predictions), FN = 4, FP = 1, TN = 19.
    np.testing.assert_array_equal(m.binary.confusion, [[26, 4], [1, 19]])
    assert m.binary.precision == pytest.approx(26 / 27)
    assert m.binary.recall == pytest.approx(26 / 30)
    assert m.binary.f1 == pytest.approx(2 * 26 / (2 * 26 + 4 + 1))
    assert not m.precision_undefined.any() and not m.recall_undefined.any()


def test_empty_classes_are_zero_with_flags_not_nan() -> None:
    # One trial: twig and ambient only; trunk never appears, leaf predicted once wrongly.
    truth = ["twig"] * 4 + ["ambient"] * 4
    pred = ["twig", "twig", "twig", "leaf", "ambient", "ambient", "ambient", "twig"]
    m = classification_metrics(truth, pred, CLASSES)
    assert np.isfinite(m.f1).all() and np.isfinite(m.precision).all()
    assert m.f1[0] == 0 and m.recall_undefined[0] and not m.precision_undefined[0]  # leaf
    assert m.f1[2] == 0 and m.recall_undefined[2] and m.precision_undefined[2]      # trunk
    f_twig = 2 * 0.75 * 0.75 / 1.5
    f_amb = 2 * 1.0 * 0.75 / 1.75
    # Averages over the classes present in truth or prediction (leaf was predicted, so it
    # counts; trunk neither occurs nor is predicted, so it does not), as scikit-learn does.
    assert m.present.tolist() == [True, True, False, True]
    assert m.macro_f1 == pytest.approx((0 + f_twig + f_amb) / 3)
    assert m.weighted_f1 == pytest.approx((4 * f_twig + 4 * f_amb) / 8)
    assert m.averages_over() == "3 of 4 classes (trunk absent)"
    json.dumps(m.to_dict())  # plain JSON, no NaN


def test_a_perfect_trial_scores_one() -> None:
    # One contact class and ambient, all right: 1.0 everywhere, not 0.5 (two of four).
    m = classification_metrics(["leaf"] * 3 + ["ambient"] * 5, ["leaf"] * 3 + ["ambient"] * 5,
                               CLASSES)
    assert m.macro_f1 == 1 and m.weighted_f1 == 1 and m.binary.f1 == 1
    assert m.present_classes == ("leaf", "ambient")


@pytest.mark.parametrize("seed", range(6))
def test_equal_to_scikit_learn_classification_report(seed: int) -> None:
    from sklearn.metrics import classification_report

    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 80))
    # Some seeds leave classes out of the truth, the prediction or both.
    pool_t = list(rng.choice(CLASSES, size=int(rng.integers(1, 5)), replace=False))
    pool_p = list(rng.choice(CLASSES, size=int(rng.integers(1, 5)), replace=False))
    truth = [str(rng.choice(pool_t)) for _ in range(n)]
    pred = [t if rng.random() < 0.6 else str(rng.choice(pool_p)) for t in truth]
    m = classification_metrics(truth, pred, CLASSES)
    ref = classification_report(truth, pred, output_dict=True, zero_division=0)
    doc = m.to_dict()
    listed = [c for c in ref if c not in ("accuracy", "macro avg", "weighted avg", "micro avg")]
    assert sorted(listed) == sorted(doc["averages_over"])
    for c in listed:
        for key, theirs in (("precision", "precision"), ("recall", "recall"), ("f1", "f1-score"),
                            ("support", "support")):
            assert abs(doc["per_class"][c][key] - ref[c][theirs]) <= 1e-9, (c, key)
    for ours, theirs in (("macro_avg", "macro avg"), ("weighted_avg", "weighted avg")):
        for key, their_key in (("precision", "precision"), ("recall", "recall"),
                               ("f1", "f1-score"), ("support", "support")):
            assert abs(doc[ours][key] - ref[theirs][their_key]) <= 1e-9, (ours, key)
    if "accuracy" in ref:
        assert abs(doc["accuracy"] - ref["accuracy"]) <= 1e-9
    # Binary, contact positive.
    bt = ["contact" if t != "ambient" else "no_contact" for t in truth]
    bp = ["contact" if p != "ambient" else "no_contact" for p in pred]
    bref = classification_report(bt, bp, labels=["contact", "no_contact"], output_dict=True,
                                 zero_division=0)["contact"]
    assert abs(m.binary.precision - bref["precision"]) <= 1e-9
    assert abs(m.binary.recall - bref["recall"]) <= 1e-9
    assert abs(m.binary.f1 - bref["f1-score"]) <= 1e-9
    assert m.binary.support == bref["support"]


def test_no_windows_at_all() -> None:
    m = classification_metrics([], [], CLASSES)
    assert m.n == 0 and m.macro_f1 == 0 and m.accuracy == 0 and m.binary.f1 == 0
    assert set(m.binary.undefined) == {"precision", "recall", "f1"}


def test_unlabeled_windows_are_counted_separately() -> None:
    m = classification_metrics([None, "leaf", None], ["twig", "leaf", "leaf"], CLASSES)
    assert m.n == 1 and m.n_unlabeled == 2 and m.accuracy == 1


def test_bad_labels() -> None:
    with pytest.raises(ValueError, match="branch"):
        classification_metrics(["branch"], ["leaf"], CLASSES)
    with pytest.raises(ValueError, match="predictions"):
        confusion_matrix(["leaf"], [], CLASSES)


def test_per_trial_table_pools_into_all() -> None:
    rows = per_trial_table({
        "bag_a": (["leaf", "ambient"], ["leaf", "ambient"]),
        "bag_b": (["trunk", "ambient", None], ["twig", "ambient", "leaf"]),
    }, CLASSES)
    assert [r["trial"] for r in rows] == ["bag_a", "bag_b", "ALL"]
    assert rows[0]["accuracy"] == 1 and rows[0]["truth_classes"] == ["leaf", "ambient"]
    assert rows[0]["macro_f1"] == 1 and rows[0]["weighted_f1"] == 1
    assert rows[1]["n"] == 2 and rows[1]["n_unlabeled"] == 1
    assert rows[2]["n"] == 4 and rows[2]["accuracy"] == pytest.approx(0.75)
    assert rows[2]["binary_f1"] == pytest.approx(1.0)


def test_binary_precision_without_an_ambient_window_is_undefined_not_one() -> None:
    """Every window of the truth is contact: no window can be a false contact, so the 1.00
    sklearn computes says nothing; texts show it as undefined, with why."""
    from contact_viewer.model.metrics import absence_notes
    from contact_viewer.model.report import metrics_tables

    truth = ["leaf"] * 6 + [None] * 3
    predicted = ["leaf", "leaf", "twig", "ambient", "leaf", "leaf", "ambient", "leaf", "leaf"]
    m = classification_metrics(truth, predicted, CLASSES)
    assert m.binary.precision == 1.0  # sklearn's number is kept
    assert set(m.binary.undefined) == {"precision", "f1"}
    assert m.binary.undefined_reason("precision") == "no ambient window in the truth"
    assert m.binary.shown("precision") == "undefined (no ambient window in the truth)"
    assert m.binary.shown("recall") == f"{5 / 6:.2f}"  # recall still means something
    notes = absence_notes(m)
    assert notes[0].startswith("no ambient window in the truth (3 windows unlabelled): binary "
                               "precision and F-1 are undefined, not 1.00")
    assert any(n.startswith("no twig window in the truth") and "1 windows were predicted twig"
               in n for n in notes)
    table = metrics_tables(m, name="audio")
    assert "undefined (no ambient window in the truth)" in table
    assert "1.00" not in table.split("Table II")[1].split("Per class")[0]
    # With ambient windows in the truth nothing is undefined.
    both = classification_metrics(["leaf", "ambient"], ["leaf", "leaf"], CLASSES)
    assert both.binary.undefined == () and both.binary.shown("precision") == "0.50"

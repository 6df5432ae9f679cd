"""A map of the evaluated windows: the features the model classified, projected to 2-D.

Every window of every trial is one point: the per-window features its head classified
(``Predictions.features``: a ``features`` model's window features, a ``fusion`` model's
embeddings), each column standardised over all windows (z-scores; constant columns
dropped), projected on the first two principal components (numpy SVD; PCA keeps the map
reproducible and needs no new dependency). Colour it by truth and mark where the prediction
differs, and windows the model confuses show where they sit among the others.

``window_map.csv`` (:func:`map_csv`): ``bag,t_s,x,y,truth,prediction,confidence,error``:
the bag's path, the window's centre in seconds from the bag's first message (what
``contact-viewer BAG --at T`` takes), the two coordinates (principal-component units), the
truth (empty when unlabelled), the prediction, its confidence and ``1`` where they differ.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from contact_viewer.model.bagpass import BagPredictions

MAP_COLUMNS = ("bag", "t_s", "x", "y", "truth", "prediction", "confidence", "error")


@dataclass(frozen=True)
class WindowMap:
    """The windows of an evaluation on the first two principal components of their features.

    Attributes:
        bags: each window's bag (its path as evaluated).
        t_s: each window's centre, seconds from its bag's first message.
        xy: shape (n, 2), the coordinates (component units; a second column of zeros when
            the features have one dimension).
        truth: each window's truth, None when unlabelled.
        prediction: each window's predicted class.
        confidence: shape (n,), the prediction's probability.
        explained: the share of the (standardised) variance each axis holds, two floats.
        n_features: the feature dimensions used (constant ones dropped).
    """

    bags: tuple[str, ...]
    t_s: npt.NDArray[np.float64]
    xy: npt.NDArray[np.float64]
    truth: tuple[str | None, ...]
    prediction: tuple[str, ...]
    confidence: npt.NDArray[np.float64]
    explained: tuple[float, float]
    n_features: int

    def __len__(self) -> int:
        return len(self.bags)

    @property
    def errors(self) -> npt.NDArray[np.bool_]:
        """Shape (n,): labelled windows predicted as another class."""
        return np.array([t is not None and t != p
                         for t, p in zip(self.truth, self.prediction, strict=True)], dtype=bool)


def principal_components(x: npt.NDArray[np.floating], k: int = 2
                         ) -> tuple[npt.NDArray[np.float64], tuple[float, ...], int]:
    """(scores shape (n, k), share of variance per component, columns used) of ``x``
    shape (n, d): columns standardised, constant ones dropped, signs fixed so each
    component's largest loading is positive (the same data always gives the same map)."""
    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    std = x.std(axis=0) if n else np.zeros(x.shape[1])
    keep = std > 1e-12
    z = (x[:, keep] - x[:, keep].mean(axis=0)) / std[keep] if keep.any() else np.zeros((n, 0))
    scores = np.zeros((n, k))
    shares = [0.0] * k
    if z.shape[1] and n > 1:
        u, s, vt = np.linalg.svd(z, full_matrices=False)
        m = min(k, len(s))
        signs = np.sign(vt[np.arange(m), np.abs(vt[:m]).argmax(axis=1)])
        signs[signs == 0] = 1.0
        scores[:, :m] = u[:, :m] * s[:m] * signs
        total = float((s ** 2).sum())
        shares[:m] = [float(v) / total if total else 0.0 for v in s[:m] ** 2]
    return scores, tuple(shares), int(keep.sum())


def window_map(results: Sequence[BagPredictions]) -> WindowMap | None:
    """The map of every window of ``results`` (None when no trial kept its features)."""
    kept = [r for r in results if r.predictions.features is not None and len(r)]
    if not kept:
        return None
    feats = [r.predictions.features for r in kept]
    if len({f.shape[1] for f in feats if f is not None}) != 1:
        return None  # trials of different feature sizes cannot share one map
    x = np.concatenate([f for f in feats if f is not None])
    scores, shares, used = principal_components(x, 2)
    bags, t_s, truth, pred, conf = [], [], [], [], []
    for r in kept:
        bags += [str(r.bag)] * len(r)
        t_s += [r.timebase.audio_s_to_s(w.center_s) for w in r.windows]
        truth += list(r.truth)
        pred += r.predicted
        conf += r.predictions.confidence.astype(np.float64).tolist()
    return WindowMap(bags=tuple(bags), t_s=np.array(t_s), xy=scores, truth=tuple(truth),
                     prediction=tuple(pred), confidence=np.array(conf),
                     explained=(shares[0], shares[1]), n_features=used)


def map_csv(m: WindowMap) -> str:
    """``window_map.csv``'s text (see the module docstring)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(MAP_COLUMNS)
    wrong = m.errors
    for i in range(len(m)):
        writer.writerow([m.bags[i], f"{m.t_s[i]:.6f}", f"{m.xy[i, 0]:.6f}",
                         f"{m.xy[i, 1]:.6f}", m.truth[i] or "", m.prediction[i],
                         f"{m.confidence[i]:.6f}", int(wrong[i])])
    return buf.getvalue()

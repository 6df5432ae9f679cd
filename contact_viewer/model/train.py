"""Training either model kind on labelled windows of several bags.

Validation is split by specimen, never by window: 50 %-overlapping windows of one bag share
half their audio, so a window-level split (the authors' scripts) leaks training audio into
validation, and the ``_split_N`` chunks of one recording are one specimen, so a split by bag
leaks too. Each bag's group is :attr:`BagExamples.group` (default: the specimen of its id,
``session.split.specimen_of``) and the split is ``session.split.split_groups``, the rule of
``contact-viewer dataset --split``: stratified by contact class, so every class is validated
when there are enough specimens.

Class balance: the loss is weighted by inverse class frequency of the training windows
(ambient windows outnumber each contact class ~2:1 in the authors' data).

For the fusion kind only the projections, fusion transformer and head train, on frozen
embeddings computed once per bag (and cached on disk when cache keys are given).

Everything is deterministic for a given ``seed`` (torch and numpy generators are seeded; the
CPU kernels used are deterministic).
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.fsio import atomic_write_file, atomic_write_text
from contact_viewer.model.base import Embeddings, require_model_extra
from contact_viewer.model.cache import ModelCache
from contact_viewer.model.config import METRICS_FILE, WEIGHTS_FILE, ModelConfig, ModelKind
from contact_viewer.model.device import EncoderRuntime
from contact_viewer.model.frozen import BagExamples as BagExamples  # its home until now
from contact_viewer.model.metrics import ClassificationMetrics, classification_metrics
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.windows import Window

if TYPE_CHECKING:
    from contact_viewer.model.augment import AugmentSettings

def training_record(result: TrainResult, bags: Sequence[Mapping[str, Any]], *,
                    window_rule: str, val_fraction: float, group: str, seed: int
                    ) -> dict[str, Any]:
    """The ``training.json`` of a run: its settings, and every bag offered with its side.

    Args:
        result: what :func:`train_model` returned.
        bags: one entry per bag read, with at least ``bag_id`` (the id given to
            :class:`BagExamples`) and ``fingerprint`` (``Fingerprint.to_dict()``); each gets
            ``split``: ``train``, ``val``, or None (no labelled window: not used).
        window_rule: the rule that labelled the windows.
        val_fraction: the wanted share of validation windows.
        group: what was kept on one side of the split (``specimen`` or ``bag``).
        seed: the run's seed.
    """
    sides = {**dict.fromkeys(result.train_bags, "train"),
             **dict.fromkeys(result.val_bags, "val")}
    cfg = result.config
    return {"kind": cfg.kind, "window_s": cfg.window_s, "stride_s": cfg.stride_s,
            "window_rule": window_rule, "val_fraction": val_fraction, "group": group,
            "seed": seed, "bags": [{**b, "split": sides.get(str(b["bag_id"]))} for b in bags],
            "train_bags": result.train_bags, "val_bags": result.val_bags}


@dataclass
class TrainResult:
    """What training produced.

    Attributes:
        out_dir: the saved model directory.
        config: the saved config.
        metrics: ``train`` and ``val`` :class:`ClassificationMetrics` (val absent without
            validation bags), of the kept (best) epoch.
        train_bags, val_bags: the split (bag ids).
        best_epoch: epoch whose weights were kept (1-based).
        history: per epoch: train loss, val loss, val macro F1.
        groups: bag id -> its split group (specimen).
        interrupted: Ctrl-C stopped the epochs; the best epoch until then was saved.
        embedded: windows of the frozen stage (computed, read from the cache).
    """

    out_dir: Path
    config: ModelConfig
    metrics: dict[str, ClassificationMetrics]
    train_bags: list[str]
    val_bags: list[str]
    best_epoch: int
    history: list[dict[str, float]] = field(default_factory=list)
    groups: dict[str, str] = field(default_factory=dict)
    interrupted: bool = False
    embedded: tuple[int, int] = (0, 0)

    def to_dict(self) -> dict[str, Any]:
        return {"metrics": {k: m.to_dict() for k, m in self.metrics.items()},
                "train_bags": self.train_bags, "val_bags": self.val_bags,
                "groups": self.groups, "best_epoch": self.best_epoch, "history": self.history,
                "interrupted": self.interrupted}


def split_bags(bags: Sequence[BagExamples], val_fraction: float, seed: int,
               ) -> tuple[list[str], list[str]]:
    """Bag ids for training and validation, whole groups (specimens) to one side.

    The rule of ``contact-viewer dataset --split`` (``session.split.split_groups``): each
    group weighs its labelled windows and is stratified by its most frequent non-ambient
    truth (``ambient`` when it has none); ``val_fraction`` is the wanted share of windows.
    """
    from contact_viewer.session.split import split_groups, stratum_of

    if not 0 <= val_fraction < 1:
        raise ModelError(f"val_fraction={val_fraction} must be in [0, 1)")
    ids = [b.bag_id for b in bags]
    if len(set(ids)) != len(ids):
        raise ModelError("bag ids must be unique (the validation split is by bag)")
    sizes: dict[str, int] = {}
    counts: dict[str, dict[str, int]] = {}
    for b in bags:
        g = b.split_group
        per_class = counts.setdefault(g, {})
        sizes.setdefault(g, 0)
        for w in b.windows:
            if w.truth is not None:
                sizes[g] += 1
                per_class[w.truth] = per_class.get(w.truth, 0) + 1
    strata = {g: stratum_of(c, AMBIENT) for g, c in counts.items()}
    val_groups = split_groups(sizes, val_fraction, seed, strata=strata)
    val = sorted(b.bag_id for b in bags if b.split_group in val_groups)
    train = [i for i in ids if i not in set(val)]
    return train, val


def _labelled(windows: Sequence[Window], classes: Sequence[str]) -> tuple[list[int], list[int]]:
    lookup = {c: i for i, c in enumerate(classes)}
    keep, y = [], []
    for k, w in enumerate(windows):
        if w.truth is not None and w.truth in lookup:
            keep.append(k)
            y.append(lookup[w.truth])
    return keep, y


def train_model(
    kind: ModelKind,
    examples_by_bag: Sequence[BagExamples | tuple[Any, ...]],
    *,
    out_dir: Path | str,
    val_fraction: float = 0.2,
    seed: int = 0,
    epochs: int = 200,
    config: ModelConfig | None = None,
    lr: float | None = None,
    weight_decay: float = 0.02,
    batch_size: int = 64,
    patience: int = 30,
    encoders: Mapping[str, Path | str] | None = None,
    cache: ModelCache | None = None,
    cache_keys: Mapping[str, Mapping[str, Any]] | None = None,
    threads: int | None = None,
    augment: AugmentSettings | Mapping[str, AugmentSettings] | None = None,
    augment_seed: int | None = None,
    on_epoch: Callable[[dict[str, float]], None] | None = None,
    runtime: EncoderRuntime | None = None,
    on_embed: Callable[[str, int, int], None] | None = None,
) -> TrainResult:
    """Train a model and save it (``config.json``, ``model.safetensors``, ``metrics.json``).

    Args:
        kind: ``features`` or ``fusion``.
        examples_by_bag: one :class:`BagExamples` (or equal tuple) per bag.
        out_dir: model directory to write (created; existing files replaced).
        val_fraction: share of labelled windows (per contact class) held out for validation,
            whole specimens (:attr:`BagExamples.group`) to one side; 0 = none.
        seed: seed of the split, initialisation and batch order.
        epochs: maximum epochs.
        config: starting config (window length, feature / fusion settings, encoder paths);
            default ``ModelConfig(kind=kind)``. Its ``kind`` must match.
        lr: AdamW learning rate (default 3e-3 features, 1e-4 fusion).
        weight_decay: AdamW weight decay.
        batch_size: windows per step.
        patience: stop after this many epochs without a better validation macro F1.
        encoders: encoder name -> local path overriding the config (fusion). The saved
            config records the paths used.
        cache, cache_keys: on-disk cache and a key per bag id (``{"bag": fingerprint}``) for
            the fusion embeddings; without keys they are computed once in memory.
        threads: torch CPU threads while the head trains (restored afterwards). Default 1
            for the features kind: its tiny MLP gains nothing from threads, and on a busy
            2-core machine OpenMP spin-waiting made it 6x slower (7.6 s against 1.2 s).
        augment: augmented copies of the training bags' windows (``model.augment``; never
            of validation bags), trained on with the originals; fusion copies are cached
            under their bag's key plus the augmentation's identity; a mapping gives each
            training bag id its own (its embodiment's noise WAVs). None: no augmentation.
        augment_seed: seed of the augmentation's draws (default ``seed``).
        on_epoch: called after each epoch with its history entry (epoch, train_loss, and
            val_loss / val_macro_f1 with validation). Ctrl-C during the epochs stops
            training: the best epoch so far is saved and :attr:`TrainResult.interrupted` set.
        runtime: device, batch size and precision of the fusion encoders (default auto).
        on_embed: hears each encoder batch (bag id, windows done, windows of the bag).

    Returns:
        :class:`TrainResult` with train / val metrics of the kept epoch.

    Raises:
        ModelError: no labelled windows, bad split settings, a missing encoder, images
            needed but absent, or PyTorch not installed (the ``model`` extra).
    """
    require_model_extra("training")
    import torch

    bags = [b if isinstance(b, BagExamples) else BagExamples(*b) for b in examples_by_bag]
    if not bags:
        raise ModelError("no bags to train on")
    cfg = config if config is not None else ModelConfig(kind=kind)
    if cfg.kind != kind:
        raise ModelError(f"config is of kind {cfg.kind!r}, asked to train {kind!r}")
    if encoders:
        cfg = replace(cfg, encoders=cfg.encoders.with_refs(
            {name: str(path) for name, path in encoders.items()}))
    problems = cfg.validate()
    if problems:
        raise ModelError("invalid model config: " + "; ".join(problems))
    for b in bags:
        for w in b.windows:
            if abs((w.end_s - w.start_s) - cfg.window_s) > 1e-6:
                raise ModelError(f"bag {b.bag_id}: a {w.end_s - w.start_s:g} s window, the config "
                                 f"says window_s={cfg.window_s:g}")

    train_ids, val_ids = split_bags(bags, val_fraction, seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    from contact_viewer.model.frozen import EmbedStats, augmented_bags, embedder

    fit_bags, keys = list(bags), dict(cache_keys or {})
    if augment is not None:
        a_seed = seed if augment_seed is None else augment_seed
        for b in (b for b in bags if b.bag_id in set(train_ids)):
            s = augment[b.bag_id] if isinstance(augment, Mapping) else augment
            for dup, dup_key in augmented_bags(b, s, a_seed, cfg.classes, keys.get(b.bag_id)):
                fit_bags.append(dup)
                if dup_key is not None:
                    keys[dup.bag_id] = dup_key
    fit_ids = train_ids + [b.bag_id for b in fit_bags[len(bags):]]

    # -- the frozen stage, once per bag ---------------------------------------------------
    stats = EmbedStats()
    if cfg.kind == "fusion":
        cfg = cfg.with_absolute_encoders()  # the saved config names them so
    embed = embedder(cfg, cache, keys if cache_keys is not None else None, runtime,
                     on_embed=on_embed, stats=stats)
    per_bag: dict[str, tuple[Embeddings, npt.NDArray[np.int64]]] = {}
    for b in fit_bags:
        keep, y = _labelled(b.windows, cfg.classes)
        if not keep:
            continue
        wins = [b.windows[k] for k in keep]
        per_bag[b.bag_id] = (embed(b, wins), np.asarray(y, dtype=np.int64))
    train_ids = [i for i in train_ids if i in per_bag]
    fit_ids = [i for i in fit_ids if i in per_bag]
    val_ids = [i for i in val_ids if i in per_bag]
    if not train_ids:
        raise ModelError("no labelled windows in the training bags")
    if kind == "fusion":
        # Sizes as the encoders produced them (read from their configs), so bags served
        # from the cache never force the encoders to load.
        first = per_bag[train_ids[0]][0]
        cfg = replace(cfg, fusion=replace(cfg.fusion, input_dims={
            n: int(v.shape[1]) for n, v in first.items()}))

    def stack(ids: list[str]) -> tuple[Embeddings, npt.NDArray[np.int64]]:
        names = per_bag[ids[0]][0].keys()
        return ({n: np.concatenate([per_bag[i][0][n] for i in ids]) for n in names},
                np.concatenate([per_bag[i][1] for i in ids]))

    x_train, y_train = stack(fit_ids)
    x_val, y_val = stack(val_ids) if val_ids else (None, None)

    # -- the trainable head -----------------------------------------------------------------
    n_threads = threads if threads is not None else (1 if kind == "features" else None)
    previous_threads = torch.get_num_threads()
    if n_threads is not None:
        torch.set_num_threads(n_threads)
    try:
        net, extra, history, best_epoch, metrics, interrupted = _fit(
            kind, cfg, x_train, y_train, x_val, y_val, seed=seed, epochs=epochs, lr=lr,
            weight_decay=weight_decay, batch_size=batch_size, patience=patience,
            on_epoch=on_epoch)
    finally:
        torch.set_num_threads(previous_threads)

    # -- save ---------------------------------------------------------------------------------
    from safetensors.numpy import save_file

    tensors = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in net.state_dict().items()}
    tensors |= extra
    cfg.save(out)
    atomic_write_file(out / WEIGHTS_FILE,
                      lambda tmp: save_file(tensors, str(tmp), metadata={"kind": kind}))
    result = TrainResult(out, cfg, metrics, train_ids, val_ids, best_epoch, history,
                         groups={b.bag_id: b.split_group for b in bags},
                         interrupted=interrupted, embedded=(stats.computed, stats.cached))
    atomic_write_text(out / METRICS_FILE,
                      json.dumps({**result.to_dict(), "seed": seed}, indent=2) + "\n")
    return result


def _fit(kind: ModelKind, cfg: ModelConfig, x_train: Embeddings, y_train: npt.NDArray[np.int64],
         x_val: Embeddings | None, y_val: npt.NDArray[np.int64] | None, *, seed: int,
         epochs: int, lr: float | None, weight_decay: float, batch_size: int, patience: int,
         on_epoch: Callable[[dict[str, float]], None] | None = None,
         ) -> tuple[Any, dict[str, npt.NDArray[np.float32]], list[dict[str, float]], int,
                    dict[str, ClassificationMetrics], bool]:
    """Train the head; returns it (best epoch's weights), extra tensors, history, metrics,
    and whether Ctrl-C stopped it."""
    import torch

    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    n_classes = len(cfg.classes)
    extra: dict[str, npt.NDArray[np.float32]] = {}
    if kind == "features":
        from contact_viewer.model.features_model import MIN_STD
        from contact_viewer.model.heads import MLPHead

        feats = x_train["features"]
        mean = feats.mean(axis=0).astype(np.float32)
        std = np.maximum(feats.std(axis=0), MIN_STD).astype(np.float32)
        extra = {"feature_mean": mean, "feature_std": std}
        net: torch.nn.Module = MLPHead(feats.shape[1], cfg.hidden, n_classes, cfg.dropout)

        def to_inputs(x: Embeddings) -> dict[str, torch.Tensor]:
            return {"features": torch.from_numpy((x["features"] - mean) / std)}

        def forward(batch: dict[str, torch.Tensor]) -> torch.Tensor:
            out: torch.Tensor = net(batch["features"])
            return out
        default_lr = 3e-3
    else:
        from contact_viewer.model.heads import FusionHead, token_groups

        f = cfg.fusion
        names = [n for n in ("ast", "clap", "vit") if n in f.input_dims]
        net = FusionHead(f.input_dims, token_groups(names, f.tokens), n_classes,
                         d_model=f.d_model, n_layers=f.n_layers, n_heads=f.n_heads,
                         ff_dim=f.ff_dim, dropout=f.dropout)

        def to_inputs(x: Embeddings) -> dict[str, torch.Tensor]:
            return {n: torch.from_numpy(np.ascontiguousarray(x[n])) for n in names}

        def forward(batch: dict[str, torch.Tensor]) -> torch.Tensor:
            out: torch.Tensor = net(batch)
            return out
        default_lr = 1e-4

    counts = np.bincount(y_train, minlength=n_classes).astype(np.float64)
    weights = np.where(counts > 0, counts.sum() / (n_classes * np.maximum(counts, 1)), 0.0)
    loss_fn = torch.nn.CrossEntropyLoss(weight=torch.tensor(weights, dtype=torch.float32))
    opt = torch.optim.AdamW(net.parameters(), lr=lr or default_lr, weight_decay=weight_decay)
    train_in = to_inputs(x_train)
    train_y = torch.from_numpy(y_train)
    val_in = to_inputs(x_val) if x_val is not None else None
    val_y = torch.from_numpy(y_val) if y_val is not None else None
    n = len(y_train)

    def evaluate(inputs: dict[str, torch.Tensor], y: torch.Tensor
                 ) -> tuple[float, npt.NDArray[np.int64]]:
        net.eval()
        with torch.inference_mode():
            logits = forward(inputs)
            loss = float(loss_fn(logits, y))
        return loss, logits.argmax(dim=1).numpy()

    history: list[dict[str, float]] = []
    best: tuple[float, float] = (-math.inf, -math.inf)
    best_state = copy.deepcopy(net.state_dict())
    best_epoch, since_best = 0, 0
    interrupted = False
    try:
        for epoch in range(1, epochs + 1):
            net.train()
            order = torch.randperm(n, generator=gen)
            total = 0.0
            for lo in range(0, n, batch_size):
                idx = order[lo:lo + batch_size]
                opt.zero_grad()
                loss = loss_fn(forward({k: v[idx] for k, v in train_in.items()}), train_y[idx])
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
            entry = {"epoch": float(epoch), "train_loss": total / n}
            if val_in is not None and val_y is not None:
                val_loss, pred = evaluate(val_in, val_y)
                f1 = classification_metrics(y_val, pred, cfg.classes).macro_f1  # type: ignore[arg-type]
                entry |= {"val_loss": val_loss, "val_macro_f1": f1}
                score = (f1, -val_loss)
            else:
                score = (0.0, -entry["train_loss"])
            history.append(entry)
            if score > best:
                best, best_epoch, since_best = score, epoch, 0
                best_state = copy.deepcopy(net.state_dict())
            else:
                since_best += 1
            if on_epoch is not None:
                on_epoch(entry)
            if since_best >= patience:
                break
    except KeyboardInterrupt:
        if best_epoch == 0:  # not one epoch finished: nothing worth saving
            raise
        interrupted = True  # the best epoch so far is kept and saved
    net.load_state_dict(best_state)

    metrics = {"train": classification_metrics(y_train, evaluate(train_in, train_y)[1],
                                               cfg.classes)}
    if val_in is not None and val_y is not None:
        metrics["val"] = classification_metrics(y_val, evaluate(val_in, val_y)[1], cfg.classes)  # type: ignore[arg-type]

    return net, extra, history, best_epoch, metrics, interrupted

"""``train``: a model directory from labelled bags.

Each bag's windows (``window_s`` long, every ``stride_s``) are labelled by the window rule
from its label file's intervals, or from the automatic segmentation when it has none (see
``contact_viewer.model.bagpass``). Validation is split by specimen (``val``, ``group``; the
rule of ``dataset --split``), stratified by contact class. The model directory gets
``config.json``, ``model.safetensors``, ``metrics.json`` (the library's), ``metrics.txt``
(the tables of :attr:`TrainRun.text`) and ``training.json``: the window rule, the split
grouping, and per bag its fingerprint, group, side, windows and truth source (``evaluate``
warns about bags whose fingerprint is listed there).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

from contact_viewer import stopping
from contact_viewer.commands.common import discover
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import (
    BagError,
    ConfigError,
    ContactViewerError,
    ModelError,
    ParameterError,
)
from contact_viewer.fsio import check_writable
from contact_viewer.model.device import EncoderRuntime, unused_runtime
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES, WindowRule

if TYPE_CHECKING:
    from contact_viewer.config import AppConfig
    from contact_viewer.model.augment import AugmentSettings
    from contact_viewer.model.config import ModelConfig, ModelKind
    from contact_viewer.model.frozen import BagExamples
    from contact_viewer.model.train import TrainResult

#: The encoders a fusion model names (``--ast``, ``--clap``, ``--vit``).
ENCODERS = ("ast", "clap", "vit")


@dataclass(frozen=True)
class TrainSettings:
    """What ``train`` needs besides the bags.

    Attributes:
        kind: ``features`` (handcrafted features + MLP) or ``fusion`` (AST / CLAP / ViT).
        out: the model directory to write.
        session: reading, segmentation, noise references, label files.
        window_s: window length, seconds; None = 0.8 or ``model_config``'s.
        stride_s: hop between windows, seconds; None = 0.4 or ``model_config``'s.
        val: share of labelled windows (per contact class) held out for validation, whole
            groups to one side, in [0, 1) (0: none).
        group: what stays on one side of the split: ``specimen`` (the bag name without a
            trailing ``_split_N`` or ``_N`` / ``.N``) or ``bag``.
        window_rule: which windows get a class, ``majority`` or ``inside``.
        seed: seed of split, weights and batches.
        epochs: maximum epochs; None = the library's (200, stopping 30 after the best).
        model_config: a starting ``config.json`` (its sizes, encoder paths); the fields
            above override it.
        encoders: fusion encoder checkpoints, name (``ast``, ``clap``, ``vit``) -> path.
        augment: the paper's augmentation of the training windows (``model.augment``);
            None: off. Its ``noise`` WAVs are injected into every training bag; without
            them, each bag gets its embodiment's from ``augment_noise``.
        augment_noise: motor-noise WAVs per embodiment (``probe``, ``robot``; the config's
            ``[augment.noise]``), used when ``augment.noise`` is empty.
        augment_seed: seed of the augmentation's draws; None = ``seed``.
        runtime: device, batch size and precision of the fusion encoders.
        allow_missing_class: train although a class of the model has no labelled window
            (``--allow-missing-class``; a warning instead of a ModelError). Fewer than
            ``model.class_counts.MIN_CLASS_WINDOWS`` training windows of a class is always
            a warning.
    """

    kind: ModelKind
    out: Path
    session: BagSettings = field(default_factory=BagSettings)
    window_s: float | None = None
    stride_s: float | None = None
    val: float = 0.2
    group: Literal["specimen", "bag"] = "specimen"
    window_rule: WindowRule = DEFAULT_WINDOW_RULE
    seed: int = 0
    epochs: int | None = None
    model_config: Path | None = None
    encoders: Mapping[str, Path] = field(default_factory=lambda: MappingProxyType({}))
    augment: AugmentSettings | None = None
    augment_noise: Mapping[str, tuple[Path, ...]] = field(
        default_factory=lambda: MappingProxyType({}))
    augment_seed: int | None = None
    runtime: EncoderRuntime = field(default_factory=EncoderRuntime)
    allow_missing_class: bool = False

    def augment_for(self, bag: Path) -> AugmentSettings | None:
        """The augmentation of one training bag: ``augment`` with its noise WAVs, else with
        those of the bag's embodiment (``robot`` in the file name, else ``probe``)."""
        from dataclasses import replace

        from contact_viewer.session.analysis import embodiment_from_filename

        if self.augment is None or self.augment.noise:
            return self.augment
        return replace(self.augment,
                       noise=tuple(self.augment_noise.get(embodiment_from_filename(bag), ())))

    def __post_init__(self) -> None:
        object.__setattr__(self, "encoders", MappingProxyType(
            {n: Path(p).expanduser().resolve() for n, p in self.encoders.items()}))
        unknown = set(self.encoders) - set(ENCODERS)
        if unknown:
            raise ModelError(f"unknown encoder(s) {', '.join(sorted(unknown))}; known: "
                             f"{', '.join(ENCODERS)}")
        if not 0 <= self.val < 1:
            raise ParameterError(f"--val {self.val} must be a fraction in [0, 1)")
        if self.epochs is not None and self.epochs < 1:
            raise ParameterError(f"--epochs {self.epochs} must be >= 1")
        if self.window_rule not in WINDOW_RULES:
            raise ParameterError(f"window rule {self.window_rule!r} is unknown; known: "
                                 f"{', '.join(WINDOW_RULES)}")
        if self.group not in ("specimen", "bag"):
            raise ParameterError(f"group {self.group!r} must be specimen or bag")


@dataclass
class TrainRun:
    """What ``train`` made.

    Attributes:
        out_dir: the model directory.
        result: the library's training result (config, metrics, split, history).
        text: the tables printed (also ``metrics.txt``).
        record: ``training.json``'s content.
        failures: always empty (a bag that cannot be read stops training); kept for the
            same shape as the other commands.
        interrupted: Ctrl-C stopped the epochs; the best epoch so far was saved.
    """

    out_dir: Path
    result: TrainResult
    text: str
    record: dict[str, Any]
    failures: list[Failure] = field(default_factory=list)
    interrupted: bool = False

    @property
    def exit_status(self) -> int:
        """0, or the worst failure's status; 130 when Ctrl-C stopped the epochs, 143 SIGTERM
        (the model directory then holds the best epoch so far, complete)."""
        return stopping.exit_status() if self.interrupted else worst_status(self.failures)


def augment_settings(config: AppConfig, *, enabled: bool = False,
                     noise: Sequence[Path] = (), copies: int | None = None
                     ) -> AugmentSettings | None:
    """The augmentation asked for: ``[augment]``'s ranges with the command line's on top;
    None when neither ``enabled`` (``--augment``), ``noise`` (``--augment-noise``) nor the
    config's ``enabled`` asks for it.

    Raises:
        ConfigError: a value of ``[augment]`` out of its range, naming the config file.
        ParameterError: ``copies`` out of range.
    """
    from contact_viewer.model.augment import AugmentSettings

    if not (enabled or noise or config.augment_enabled):
        return None
    try:
        base = AugmentSettings(**config.augment)
    except ParameterError as err:
        raise ConfigError(f"[augment] {err.message}", path=config.source) from err
    changes: dict[str, Any] = {}
    if noise:
        changes["noise"] = tuple(Path(p).expanduser().resolve() for p in noise)
    if copies is not None:
        changes["copies"] = copies
    from dataclasses import replace

    return replace(base, **changes)


def model_config(settings: TrainSettings) -> ModelConfig:
    """The starting config: ``model_config`` (if any) with the settings on top.

    Raises:
        ModelError: unreadable or invalid config, a kind mismatch, encoders for features, a
            fusion model without any (naming the options ``--ast`` / ``--clap`` / ``--vit``).
    """
    from contact_viewer.model.config import ModelConfig

    data: dict[str, Any] = {}
    source = settings.model_config
    if source is not None:
        try:
            loaded = json.loads(Path(source).read_text())
        except FileNotFoundError as err:
            raise ModelError("model config not found", path=source) from err
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ModelError(f"model config cannot be read: {err}", path=source) from err
        if not isinstance(loaded, dict):
            raise ModelError("model config must be a JSON object", path=source)
        data = loaded
        if data.get("kind", settings.kind) != settings.kind:
            raise ModelError(f"config is of kind {data['kind']!r} but --kind is "
                             f"{settings.kind}", path=source)
    data["kind"] = settings.kind
    if settings.window_s is not None:
        data["window_s"] = settings.window_s
    if settings.stride_s is not None:
        data["stride_s"] = settings.stride_s
    overrides = dict(settings.encoders)
    if overrides and settings.kind != "fusion":
        raise ModelError(f"--{'/--'.join(overrides)} name fusion encoders; --kind is "
                         f"{settings.kind}")
    if overrides:
        encoders = dict(data.get("encoders") or {})
        encoders.update({n: str(p) for n, p in overrides.items()})
        data["encoders"] = encoders
    named = data.get("encoders")
    if settings.kind == "fusion" and not (isinstance(named, dict)
                                          and any(named.get(n) for n in ENCODERS)):
        keys = "encoders.ast / encoders.clap / encoders.vit"
        where = f"{keys} in {source}" if source is not None else f"{keys} in a --model-config file"
        raise ModelError("a fusion model needs at least one encoder: give --ast DIR, --clap DIR "
                         f"and/or --vit FILE (or {where})")
    return ModelConfig.from_dict(data, source=source or "command line")


def needs_images(config: ModelConfig) -> bool:
    """Whether a model of this config reads camera frames."""
    if config.kind == "fusion":
        return config.encoders.vit is not None
    return config.features.image_stats


def bag_id(bag: Path, taken: set[str], fingerprint_hex: str) -> str:
    """A unique name for a bag (the split unit): its name, plus a short fingerprint on a
    clash."""
    name = bag.name
    if name in taken:
        name = f"{name}-{fingerprint_hex[:8]}"
    taken.add(name)
    return name


def train(bags: Sequence[Path], settings: TrainSettings,
          progress: Progress | None = None) -> TrainRun:
    """Train a model on the windows of ``bags`` (folders: every bag found in them) and save
    it in ``settings.out``.

    Every bag is read before training starts; if any cannot be (or a folder holds none),
    each is reported and nothing is trained.

    Raises:
        ModelError: the model extra is missing, the model config is unusable, an encoder
            path does not exist (all before any bag is read).
        OutputError: ``out`` cannot be written (before any bag is read).
        BagError: no bag at all.
        ContactViewerError: some bags could not be read (exit status: the worst of theirs).
    """
    from contact_viewer.model.bagpass import prepare_session, training_examples
    from contact_viewer.model.base import require_model_extra
    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.split import specimen_of

    progress = progress or Progress()
    require_model_extra("training" if settings.kind == "features" else "the fusion model")
    cfg = model_config(settings)  # every config problem before any bag is read
    if unused := unused_runtime(cfg.kind, settings.runtime):
        progress.warn(f"--kind {cfg.kind}: {unused}")
    if cfg.kind == "fusion":
        from contact_viewer.model.encoders import check_encoder_paths

        check_encoder_paths({n: p for n in ENCODERS
                             if (p := cfg.resolve_encoder(n, None)) is not None})
    check_writable(settings.out, folder=True)
    found, failures = discover(bags, progress)
    if not found:
        raise BagError("no bags to work on")
    images = needs_images(cfg)
    session = settings.session
    if settings.augment is not None:
        from contact_viewer.model.augment import check_noise_files

        check_noise_files([*settings.augment.noise,
                           *(p for ps in settings.augment_noise.values() for p in ps)])
    augment: dict[str, AugmentSettings] = {}

    examples = []
    cache_keys: dict[str, dict[str, Any]] = {}
    provenance: list[dict[str, Any]] = []
    taken: set[str] = set()
    progress.begin(len(found), "reading")
    for bag in found:
        progress.start(bag.name)
        try:
            prepared = prepare_session(BagSession.open(bag, session.session_for(bag)),
                                       window_s=cfg.window_s, stride_s=cfg.stride_s,
                                       window_rule=settings.window_rule, needs_images=images)
        except ContactViewerError as err:
            failures.append(progress.fail(bag, err))
            continue
        name = bag_id(bag, taken, prepared.fingerprint.sha)
        group = name if settings.group == "bag" else specimen_of(bag)
        examples.append(training_examples(prepared, name, group=group))
        cache_keys[name] = prepared.cache_key
        if (bag_augment := settings.augment_for(bag)) is not None:
            augment[name] = bag_augment
        labelled = sum(w.truth is not None for w in prepared.windows)
        classes = sorted({w.truth for w in prepared.windows if w.truth is not None})
        provenance.append({"bag_id": name, "bag": str(bag), "group": group,
                           "fingerprint": prepared.fingerprint.to_dict(),
                           "windows": len(prepared.windows),
                           "labelled": labelled, "classes": classes,
                           "truth_source": prepared.truth_source,
                           "label_file": str(prepared.label_file) if prepared.label_file
                           else None, "noise_ref": str(prepared.noise_ref_path)
                           if prepared.noise_ref_path else None})
        for w in prepared.warnings:
            progress.warn(w if str(bag) in w else f"{bag}: {w}")
        progress.note(f"{bag}: {len(prepared.windows)} windows, {labelled} labelled "
                      f"({', '.join(classes) or 'none'}), truth from "
                      f"{prepared.truth_source.replace('_', ' ')}")
        progress.advance()
    progress.close()
    if failures:
        stop = ContactViewerError("not training: some bags could not be read (fix them or "
                                  "leave them out)")
        stop.exit_code = worst_status(failures)
        raise stop
    from contact_viewer.model.class_counts import class_windows, missing_classes

    labelled_by_class = class_windows(examples, cfg.classes)
    if (missing := missing_classes(labelled_by_class)) and not settings.allow_missing_class:
        raise ModelError(f"not training: no labelled {' / '.join(missing)} window in the "
                         f"{len(found)} bags ({_counts_text(labelled_by_class)}): the model "
                         "could never predict it; add bags of that class, or pass "
                         "--allow-missing-class to train without it")

    from contact_viewer.fsio import atomic_write_text
    from contact_viewer.model import ModelCache, train_model
    from contact_viewer.model.record import TABLES_FILE, write_training_record
    from contact_viewer.model.train import training_record

    kwargs: dict[str, Any] = {}
    if settings.epochs is not None:
        kwargs["epochs"] = settings.epochs
    if cfg.kind == "fusion":
        kwargs |= {"cache": ModelCache(), "cache_keys": cache_keys,
                   "runtime": settings.runtime}
    if settings.augment is not None:
        kwargs |= {"augment": augment, "augment_seed": settings.augment_seed}
    epochs = settings.epochs or 200

    def on_epoch(entry: Mapping[str, float]) -> None:
        val = (f" val {entry['val_loss']:.3f} F1 {entry['val_macro_f1']:.3f}"
               if "val_loss" in entry else "")
        # All on the bar's name (a terminal shows the name, not the status; no "/": the
        # bar keeps what follows the last one): loss, validation loss, validation macro F1.
        progress.advance(f"epoch {entry['epoch']:.0f}: loss {entry['train_loss']:.3f}{val}")

    def on_embed(name: str, done: int, total: int) -> None:
        progress.windows(done, total, name)

    progress.begin(epochs, "training")
    try:
        result = train_model(cfg.kind, examples, out_dir=settings.out,
                             val_fraction=settings.val, seed=settings.seed, config=cfg,
                             on_epoch=on_epoch, on_embed=on_embed, **kwargs)
    finally:
        progress.close()
    if cfg.kind == "fusion":
        progress.note(f"fusion embeddings: {result.embedded[0]} windows computed, "
                      f"{result.embedded[1]} read from the cache")
    if result.interrupted:
        progress.warn(f"training stopped by Ctrl-C after epoch {len(result.history)}; "
                      f"{settings.out} holds epoch {result.best_epoch}, the best so far")
    record = training_record(result, provenance, window_rule=settings.window_rule,
                             val_fraction=settings.val, group=settings.group,
                             seed=settings.seed)
    record["augment"] = None if settings.augment is None else {
        "seed": settings.seed if settings.augment_seed is None else settings.augment_seed,
        "train_copies": sum(1 for b in result.train_bags if b in augment)
        * settings.augment.copies,
        "settings": {**settings.augment.to_dict(), "noise": None},
        "noise_by_bag": {n: augment[n].to_dict()["noise"] for n in result.train_bags
                         if n in augment}}
    record["interrupted"] = result.interrupted
    _record_class_windows(record, examples, cfg.classes, result.train_bags, progress)
    text = training_text(result, record)
    out = Path(settings.out)
    atomic_write_text(out / TABLES_FILE, text + "\n")
    write_training_record(out, record)
    return TrainRun(out_dir=out, result=result, text=text, record=record,
                    interrupted=result.interrupted)


def _counts_text(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{c} {n}" for c, n in counts.items())


def _record_class_windows(record: dict[str, Any], examples: Sequence[BagExamples],
                          classes: Sequence[str], train_bags: Sequence[str],
                          progress: Progress) -> None:
    """Put the labelled windows per class (all bags, training side) and the warnings about
    thin classes in ``record`` (``training.json``), and warn."""
    from contact_viewer.model.class_counts import MIN_CLASS_WINDOWS, class_warnings, class_windows

    train_counts = class_windows(examples, classes, set(train_bags))
    record["class_windows"] = {"all": class_windows(examples, classes),
                               "train": train_counts, "minimum": MIN_CLASS_WINDOWS}
    record["class_warnings"] = class_warnings(train_counts, where="training")
    for w in record["class_warnings"]:
        progress.warn(w)


def training_text(result: TrainResult, record: Mapping[str, Any]) -> str:
    """The tables ``train`` prints and saves as ``metrics.txt``: the split, then the
    validation and training metrics in the paper's layout."""
    from contact_viewer.model.report import metrics_tables, modality_name

    name = modality_name(result.config)
    group = record["group"]
    bags = record["bags"]
    n_groups = {side: len({e["group"] for e in bags if e["split"] == side})
                for side in ("train", "val")}
    parts = [f"trained {result.config.kind} on {len(result.train_bags)} bags "
             f"({n_groups['train']} {group}s), validated on {len(result.val_bags)} "
             f"({n_groups['val']} {group}s; best epoch {result.best_epoch}); window rule "
             f"{record['window_rule']}"]
    for split in ("val", "train"):
        if split in result.metrics:
            parts += ["", f"== {split} ({', '.join(getattr(result, f'{split}_bags'))}) ==",
                      metrics_tables(result.metrics[split], name=name)]
    if "val" not in result.metrics:
        parts.append("\nno validation bags (--val 0 or too few bags): the figures above are "
                     "on the training windows")
    counts = record.get("class_windows", {}).get("train")
    if counts:
        parts.append(f"\ntraining windows per class: {_counts_text(counts)}")
    parts += [f"warning: {w}" for w in record.get("class_warnings", [])]
    return "\n".join(parts)

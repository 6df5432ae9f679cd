"""``contact-viewer train BAGS_OR_DIRS... --kind features|fusion --out DIR``: train a model.

Each bag's windows (``--window`` long, every ``--stride``) are labelled by ``--window-rule``
from its label file's intervals, or from the automatic segmentation when it has none (see
``contact_viewer.model.bagpass``). Validation is split by specimen (``--val``, ``--group``;
the rule of ``contact-viewer dataset --split``), stratified by contact class. The model
directory gets ``config.json``, ``model.safetensors``, ``metrics.json`` (the library's),
``metrics.txt`` (the printed tables) and ``training.json``: the window rule, the split
grouping, and per bag its fingerprint, group, side, windows and truth source
(``evaluate`` warns about bags whose fingerprint is listed there).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from contact_viewer.cli import common
from contact_viewer.fsio import atomic_write_text

if TYPE_CHECKING:
    from contact_viewer.model.config import ModelConfig

NAMES = ("train",)
TABLES_FILE = "metrics.txt"

#: ``--window-rule`` choices and default of ``dataset``, ``train`` and ``evaluate`` (the
#: library's ``segments.windows.WINDOW_RULES`` / ``DEFAULT_WINDOW_RULE``, written out so
#: that ``--help`` imports no numpy; a test keeps them equal).
WINDOW_RULES = ("majority", "inside")
DEFAULT_WINDOW_RULE = "majority"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "train", help="train a contact classifier on labelled bags",
        description="Train the features model (handcrafted audio features + MLP; seconds on "
                    "a CPU) or the paper's fusion model (frozen AST / CLAP / ViT-B/16 + fusion "
                    "transformer; local encoder checkpoints) on windows of the given bags. "
                    "Truth: each bag's label file, else its automatic segmentation with the "
                    "class from the file name. Folders are searched for bags recursively. "
                    "Validation is split by specimen (no recording on both sides); its "
                    "metrics are printed in the paper's layout and saved in the model "
                    "directory.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG_OR_DIR")
    p.add_argument("--kind", choices=["features", "fusion"], required=True,
                   help="features (numpy at prediction time) or fusion (AST/CLAP/ViT)")
    p.add_argument("--out", "-o", type=Path, required=True, help="model directory to write")
    p.add_argument("--window", type=float, metavar="S",
                   help="window length, seconds (default 0.8, or --model-config's)")
    p.add_argument("--stride", type=float, metavar="S",
                   help="hop between windows, seconds (default 0.4, or --model-config's)")
    p.add_argument("--val", type=float, default=0.2, metavar="FRACTION",
                   help="share of labelled windows (per contact class) held out for "
                        "validation, whole specimens to one side (default 0.2; 0 = none)")
    p.add_argument("--group", choices=["specimen", "bag"], default="specimen",
                   help="what stays on one side of the validation split: specimen (default; "
                        "the bag name without a trailing _split_N or _N / .N index, as "
                        "dataset --group specimen) or bag")
    add_window_rule_option(p, "the windows trained and validated on")
    p.add_argument("--seed", type=int, default=0, help="seed of split, weights, batches")
    p.add_argument("--epochs", type=int, metavar="N", help="maximum epochs (default 200; "
                   "training stops 30 epochs after the best validation F1)")
    p.add_argument("--model-config", type=Path, metavar="FILE",
                   help="starting model config (JSON, the config.json layout): feature or "
                        "fusion sizes, encoder paths; options given here override it")
    add_encoder_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def add_window_rule_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--window-rule majority|inside``: which windows get a class (``what`` they are for)."""
    p.add_argument("--window-rule", choices=WINDOW_RULES, default=DEFAULT_WINDOW_RULE,
                   help=f"which windows get a class ({what}): majority = at least half of the "
                        "window in one class, inside = all of it; coverage is summed over "
                        f"all intervals of a class (default {DEFAULT_WINDOW_RULE}, the rule "
                        "training was measured to work best with)")


def add_encoder_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("fusion encoders (local checkpoints; nothing is downloaded)")
    g.add_argument("--ast", type=Path, metavar="DIR", help="transformers AST checkpoint folder")
    g.add_argument("--clap", type=Path, metavar="DIR",
                   help="transformers CLAP checkpoint folder (with preprocessor_config.json)")
    g.add_argument("--vit", type=Path, metavar="FILE",
                   help="timm ViT-B/16 weights (.safetensors, or a folder holding "
                        "model.safetensors); leave out for an audio-only model")


def encoder_overrides(args: argparse.Namespace) -> dict[str, Path]:
    """``--ast/--clap/--vit`` as encoder name -> absolute path."""
    return {n: Path(getattr(args, n)).expanduser().resolve() for n in ("ast", "clap", "vit")
            if getattr(args, n, None) is not None}


def model_config(args: argparse.Namespace) -> ModelConfig:
    """The starting config: ``--model-config`` (if any) with the command line on top.

    Raises:
        ModelError: unreadable or invalid config, a kind mismatch, encoders for features.
    """
    from contact_viewer.errors import ModelError
    from contact_viewer.model.config import ModelConfig

    data: dict[str, Any] = {}
    source = args.model_config
    if source is not None:
        try:
            loaded = json.loads(Path(source).read_text())
        except FileNotFoundError:
            raise ModelError("model config not found", path=source) from None
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ModelError(f"model config cannot be read: {err}", path=source) from err
        if not isinstance(loaded, dict):
            raise ModelError("model config must be a JSON object", path=source)
        data = loaded
        if data.get("kind", args.kind) != args.kind:
            raise ModelError(f"config is of kind {data['kind']!r} but --kind is {args.kind}",
                             path=source)
    data["kind"] = args.kind
    if args.window is not None:
        data["window_s"] = args.window
    if args.stride is not None:
        data["stride_s"] = args.stride
    overrides = encoder_overrides(args)
    if overrides and args.kind != "fusion":
        raise ModelError(f"--{'/--'.join(overrides)} name fusion encoders; --kind is "
                         f"{args.kind}")
    if overrides:
        encoders = dict(data.get("encoders") or {})
        encoders.update({n: str(p) for n, p in overrides.items()})
        data["encoders"] = encoders
    return ModelConfig.from_dict(data, source=source or "command line")


def needs_images(config: ModelConfig) -> bool:
    """Whether a model of this config reads camera frames."""
    if config.kind == "fusion":
        return config.encoders.vit is not None
    return config.features.image_stats


def bag_id(bag: Path, taken: set[str], fingerprint_hex: str) -> str:
    """A unique name for a bag (the split unit): its name, plus a short fingerprint on a clash."""
    name = bag.name
    if name in taken:
        name = f"{name}-{fingerprint_hex[:8]}"
    taken.add(name)
    return name


def run(args: argparse.Namespace) -> int:
    from contact_viewer.cli.evaluate import Progress, find_bag_paths
    from contact_viewer.errors import ContactViewerError, ParameterError
    from contact_viewer.session.split import specimen_of
    from contact_viewer.model.bagpass import PassSettings, prepare_bag, training_examples
    from contact_viewer.model.base import require_model_extra
    from contact_viewer.model.report import metrics_tables, modality_name
    from contact_viewer.model.train import TRAINING_FILE

    require_model_extra("training" if args.kind == "features" else "the fusion model")
    cfg = model_config(args)  # every config problem before any bag is read
    if cfg.kind == "fusion":
        from contact_viewer.model.fusion import check_encoder_paths

        check_encoder_paths({n: p for n in ("ast", "clap", "vit")
                             if (p := cfg.resolve_encoder(n, None)) is not None})
    if not 0 <= args.val < 1:
        raise ParameterError(f"--val {args.val} must be a fraction in [0, 1)")
    if args.epochs is not None and args.epochs < 1:
        raise ParameterError(f"--epochs {args.epochs} must be >= 1")
    bags, status = find_bag_paths(args.bags, args)
    config = common.load_app_config(args)
    read = common.read_options(args, config)
    images = needs_images(cfg)

    examples = []
    cache_keys: dict[str, dict[str, Any]] = {}
    provenance: list[dict[str, Any]] = []
    taken: set[str] = set()
    progress = Progress(len(bags), "reading")
    for bag in bags:
        progress.start(bag)
        try:
            settings = PassSettings(read=read, analysis=common.analysis_settings(args, config, bag),
                                    window_rule=args.window_rule)
            prepared = prepare_bag(bag, window_s=cfg.window_s, stride_s=cfg.stride_s,
                                   settings=settings, labels_dir=args.labels_dir,
                                   needs_images=images)
        except ContactViewerError as err:
            status = max(status, progress.fail(bag, err, args))
            continue
        name = bag_id(bag, taken, prepared.fingerprint.sha)
        group = name if args.group == "bag" else specimen_of(bag)
        examples.append(training_examples(prepared, name, group=group))
        cache_keys[name] = prepared.cache_key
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
            progress.note(f"contact-viewer: warning: {w if str(bag) in w else f'{bag}: {w}'}")
        progress.note(f"{bag}: {len(prepared.windows)} windows, {labelled} labelled "
                      f"({', '.join(classes) or 'none'}), truth from "
                      f"{prepared.truth_source.replace('_', ' ')}")
        progress.advance()
    progress.close()
    if status:
        common.error("not training: some bags could not be read (fix them or leave them out)")
        return status

    from contact_viewer.model import ModelCache, train_model

    kwargs: dict[str, Any] = {}
    if args.epochs is not None:
        kwargs["epochs"] = args.epochs
    if cfg.kind == "fusion":
        kwargs |= {"cache": ModelCache(), "cache_keys": cache_keys}
    result = train_model(cfg.kind, examples, out_dir=args.out, val_fraction=args.val,
                         seed=args.seed, config=cfg, **kwargs)

    name = modality_name(result.config)
    sides = {**dict.fromkeys(result.train_bags, "train"), **dict.fromkeys(result.val_bags, "val")}
    for entry in provenance:
        entry["split"] = sides.get(entry["bag_id"])  # None: no labelled window, not used
    n_groups = {side: len({e["group"] for e in provenance if e["split"] == side})
                for side in ("train", "val")}
    parts = [f"trained {cfg.kind} on {len(result.train_bags)} bags ({n_groups['train']} "
             f"{args.group}s), validated on {len(result.val_bags)} ({n_groups['val']} "
             f"{args.group}s; best epoch {result.best_epoch}); window rule {args.window_rule}"]
    for split in ("val", "train"):
        if split in result.metrics:
            parts += ["", f"== {split} ({', '.join(getattr(result, f'{split}_bags'))}) ==",
                      metrics_tables(result.metrics[split], name=name)]
    if "val" not in result.metrics:
        parts.append("\nno validation bags (--val 0 or too few bags): the figures above are "
                     "on the training windows")
    text = "\n".join(parts)
    print(text)
    out = Path(args.out)
    atomic_write_text(out / TABLES_FILE, text + "\n")
    atomic_write_text(out / TRAINING_FILE, json.dumps(
        {"kind": cfg.kind, "window_s": cfg.window_s, "stride_s": cfg.stride_s,
         "window_rule": args.window_rule, "val_fraction": args.val, "group": args.group,
         "seed": args.seed, "bags": provenance,
         "train_bags": result.train_bags, "val_bags": result.val_bags}, indent=2) + "\n")
    print(f"saved {out} (open predictions with: contact-viewer BAG --model {out})")
    return 0

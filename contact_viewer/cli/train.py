"""``contact-viewer train BAGS_OR_DIRS... --kind features|fusion --out DIR``: train a model
(``commands.train.train``: windows, truth, the validation split and what the model
directory gets)."""

from __future__ import annotations

import argparse
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("train",)


def register(sub: common.Subcommands) -> None:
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
    p.add_argument("--allow-missing-class", action="store_true",
                   help="train although a class has no labelled window (a warning, not an "
                        "error; the model then never predicts it). Fewer than 10 training "
                        "windows of a class is always a warning")
    p.add_argument("--val", type=float, default=0.2, metavar="FRACTION",
                   help="share of labelled windows (per contact class) held out for "
                        "validation, whole specimens to one side (default 0.2; 0 = none)")
    p.add_argument("--group", choices=["specimen", "bag"], default="specimen",
                   help="what stays on one side of the validation split: specimen (default; "
                        "the bag name without a trailing _split_N or _N / .N index, as "
                        "dataset --group specimen) or bag")
    common.add_window_rule_option(p, "the windows trained and validated on")
    p.add_argument("--seed", type=int, default=0, help="seed of split, weights, batches")
    p.add_argument("--epochs", type=int, metavar="N", help="maximum epochs (default 200; "
                   "training stops 30 epochs after the best validation F1)")
    p.add_argument("--model-config", type=Path, metavar="FILE",
                   help="starting model config (JSON, the config.json layout): feature or "
                        "fusion sizes, encoder paths; options given here override it")
    add_augment_options(p)
    common.add_device_options(p)
    common.add_encoder_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def add_augment_options(p: argparse.ArgumentParser, *, seed_default: str = "--seed") -> None:
    """``--augment``, ``--augment-noise``, ``--augment-copies``, ``--augment-seed`` (train's;
    ``embed`` takes them to fill the cache train --augment reads)."""
    g = p.add_argument_group("augmentation (training windows only; ranges in the --config "
                             "file's [augment])")
    g.add_argument("--augment", action="store_true",
                   help="the paper's augmentation: pitch / frequency scaling, time stretch, "
                        "added noise at several levels, gain, polarity, clipping, image "
                        "rotation, and recorded motor noise (--augment-noise or the config's "
                        "[augment.noise] per embodiment) injected into the training bags")
    g.add_argument("--augment-noise", nargs="+", type=Path, default=[], metavar="WAV",
                   help="recorded motor-noise WAV(s) to inject (implies --augment; replaces "
                        "the config's [augment.noise])")
    g.add_argument("--augment-copies", type=int, metavar="N",
                   help="augmented copies of each training bag (default 2)")
    g.add_argument("--augment-seed", type=int, metavar="N",
                   help=f"seed of the augmentation's draws (default {seed_default})")


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.train import TrainSettings, augment_settings, train

    config = common.load_app_config(args)
    settings = TrainSettings(
        kind=args.kind, out=args.out, session=common.bag_settings(args), window_s=args.window,
        stride_s=args.stride, val=args.val, group=args.group, window_rule=args.window_rule,
        seed=args.seed, epochs=args.epochs, model_config=args.model_config,
        encoders=common.encoder_overrides(args),
        augment=augment_settings(config, enabled=args.augment, noise=args.augment_noise,
                                 copies=args.augment_copies),
        augment_noise=config.augment_noise, augment_seed=args.augment_seed,
        runtime=common.encoder_runtime(args), allow_missing_class=args.allow_missing_class)
    run = train(args.bags, settings, common.progress(args))
    print(run.text)
    print(f"saved {run.out_dir} (open predictions with: contact-viewer BAG --model "
          f"{run.out_dir})")
    return run.exit_status

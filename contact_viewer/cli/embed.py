"""``contact-viewer embed BAGS_OR_DIRS... (--model DIR | --ast DIR --clap DIR [--vit FILE])
[--augment ...]``: fill the fusion embedding cache (``commands.embed.embed``), so ``train``
(also ``train --augment`` with the same augmentation options) and ``evaluate`` on the same
windows only read embeddings."""

from __future__ import annotations

import argparse
from pathlib import Path

from contact_viewer.cli import common
from contact_viewer.cli.train import add_augment_options

NAMES = ("embed",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "embed", help="compute and cache the fusion embeddings of bags",
        description="Run the fusion model's frozen encoders (AST / CLAP / ViT-B/16) over "
                    "every window of the given bags and store the embeddings in the cache "
                    "($CONTACT_VIEWER_CACHE or ~/.cache/contact-viewer), keyed by content, "
                    "so train, evaluate and view --model on the same windows do not run "
                    "the encoders again. Bags already in the cache are skipped. Folders "
                    "are searched for bags recursively. Ctrl-C keeps what was stored.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG_OR_DIR")
    p.add_argument("--model", type=Path, metavar="DIR",
                   help="a fusion model directory: its encoders, window and stride")
    p.add_argument("--model-config", type=Path, metavar="FILE",
                   help="without --model: the fusion config.json train will start from")
    p.add_argument("--window", type=float, metavar="S",
                   help="window length, seconds (default: the model's / config's, 0.8)")
    p.add_argument("--stride", type=float, metavar="S",
                   help="hop between windows, seconds (default: the model's / config's, 0.4)")
    common.add_window_rule_option(p, "the windows train will fit on")
    add_augment_options(p, seed_default="0, train's default --seed; give embed the seed "
                                         "train will use")
    common.add_encoder_options(p)
    common.add_device_options(p)
    common.add_executor_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.embed import EmbedSettings, embed
    from contact_viewer.commands.train import augment_settings

    config = common.load_app_config(args)
    settings = EmbedSettings(
        model=args.model, model_config=args.model_config,
        encoders=common.encoder_overrides(args), session=common.bag_settings(args),
        window_s=args.window, stride_s=args.stride, window_rule=args.window_rule,
        runtime=common.encoder_runtime(args), executor=common.executor_settings(args),
        augment=augment_settings(config, enabled=args.augment, noise=args.augment_noise,
                                 copies=args.augment_copies),
        augment_noise=config.augment_noise,
        augment_seed=0 if args.augment_seed is None else args.augment_seed)
    run = embed(args.bags, settings, common.progress(args, lines=True))
    done = sum(r.status == "embedded" for r in run.results)
    cached = sum(r.status == "cached" for r in run.results)
    print(f"{done} bags embedded, {cached} already cached, {len(run.failures)} failed; "
          f"cache {run.cache_dir}")
    return run.exit_status

"""``contact-viewer dataset BAGS... --out DIR``: windows of labelled audio plus camera frames
(``commands.dataset.export_dataset``; the layout, the naming and the split rule are there).
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("dataset",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "dataset", help="cut labelled bags into a training set (WAV + JPEG + dataset.csv)",
        description="For windows labelled by the window rule (the label file's intervals, "
                    "else the automatic ones), write the audio as 16 kHz mono WAV (denoised "
                    "once per bag when a noise reference is set), the camera frame nearest "
                    "the window's centre as JPEG, and DIR/dataset.csv with columns "
                    "audio_file,image_file,category,bag,embodiment,t_start_s,t_end_s,"
                    "segment,source[,split]. Times are seconds from the bag's first message. "
                    "Folders are searched for bags recursively.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG_OR_DIR")
    p.add_argument("--out", "-o", type=Path, required=True, help="dataset folder")
    p.add_argument("--window", type=float, default=0.8, metavar="S",
                   help="window length, seconds (default 0.8)")
    p.add_argument("--stride", type=float, default=0.4, metavar="S",
                   help="hop between windows, seconds (default 0.4)")
    p.add_argument("--split", type=float, metavar="FRACTION",
                   help="put about this fraction of windows in validation (split column "
                        "train/val), whole groups to one side")
    p.add_argument("--seed", type=int, default=0, help="seed of the split (default 0)")
    p.add_argument("--group", choices=["bag", "specimen"], default="bag",
                   help="what stays on one side of the split: bag (default) or specimen "
                        "(the bag name without a trailing _split_N or _N / .N index); "
                        "train splits its validation the same way")
    common.add_window_rule_option(p, "the windows exported")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a dataset already in --out (the files its manifest lists)")
    common.add_executor_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.dataset import (
        DatasetCommandSettings,
        DatasetSettings,
        export_dataset,
    )

    dataset = DatasetSettings(window_s=args.window, stride_s=args.stride, split=args.split,
                              seed=args.seed, group=args.group, window_rule=args.window_rule)
    settings = DatasetCommandSettings(out=args.out, dataset=dataset,
                                      session=common.bag_settings(args),
                                      overwrite=args.overwrite,
                                      executor=common.executor_settings(args))
    result = export_dataset(args.bags, settings, common.progress(args))
    counts = Counter(r.category for r in result.rows)
    line = f"{result.manifest}: {len(result.rows)} windows from {len(result.bags)} bags"
    if counts:
        line += " (" + ", ".join(f"{c} {n}" for c, n in sorted(counts.items())) + ")"
    if dataset.split is not None:
        splits = Counter(r.split for r in result.rows)
        line += (f"; train {splits.get('train', 0)}, val {splits.get('val', 0)} "
                 f"(by {dataset.group})")
    line += f"; window rule {dataset.window_rule}"
    print(line)
    return max((code for _bag, _message, code in result.errors), default=0)

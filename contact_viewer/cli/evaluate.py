"""``contact-viewer evaluate BAGS... --model DIR``: metrics of a trained model, and the viewer
(``commands.evaluate.evaluate``: what is scored, what is refused, the files written).

Model directory problems are reported before any bag is read, exit status 4; ``--strict``
refuses bags the model was trained on (exit status 4).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("evaluate",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "evaluate", help="metrics of a trained model on labelled bags, shown in the viewer",
        description="Predict every window of each bag with a trained model and compare with "
                    "the truth (the label file's intervals, else the automatic segmentation). "
                    "Prints per-class precision/recall/F1, macro F1, binary contact F1, "
                    "confusion matrices and a per-trial table, then the most confident errors "
                    "each with the command that opens it (contact-viewer BAG --model DIR --at "
                    "T); figures a class absent from the truth leaves meaningless read "
                    "'undefined'. --out writes predictions.csv, report.json, report.md, "
                    "confusion pictures and window_map.csv (PCA of the windows' features). "
                    "Opens one recording per bag plus a summary (or --save DIR, or "
                    "--no-viewer). Folders are searched for bags recursively.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG_OR_DIR")
    p.add_argument("--model", type=Path, required=True, metavar="DIR", help="model directory")
    p.add_argument("--out", "-o", type=Path, metavar="REPORT_DIR",
                   help="write predictions.csv, report.json, report.md, confusion*.png, window_map.csv here "
                        "(and, without a display or --save, the recordings)")
    p.add_argument("--window", type=float, metavar="S",
                   help="window length the model must have been trained on, seconds "
                        "(default: the model's)")
    p.add_argument("--stride", type=float, metavar="S",
                   help="hop between windows, seconds (default: the model's)")
    p.add_argument("--no-cache", action="store_true",
                   help="neither read nor write the prediction cache")
    p.add_argument("--overwrite", action="store_true",
                   help="replace recordings (--save) and report files (--out) that already "
                        "exist (default: refuse, naming them, before any work)")
    p.add_argument("--strict", action="store_true",
                   help="refuse (exit 4) when a bag was one the model was trained or "
                        "validated on (its fingerprint is in the model's training.json); "
                        "without it such a bag is named in a warning")
    common.add_window_rule_option(p, "the windows scored")
    common.add_device_options(p)
    common.add_encoder_options(p)
    g = p.add_argument_group("viewer")
    g.add_argument("--no-viewer", action="store_true",
                   help="metrics and files only: open no recording (frames are not read)")
    common.add_output_options(p)
    common.add_executor_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.evaluate import EvaluateSettings, evaluate

    settings = EvaluateSettings(
        model=args.model, session=common.bag_settings(args), out=args.out,
        window_s=args.window, stride_s=args.stride, cache=not args.no_cache,
        overwrite=args.overwrite, strict=args.strict, window_rule=args.window_rule,
        encoders=common.encoder_overrides(args), viewer=not args.no_viewer,
        output=common.viewer_output(args), executor=common.executor_settings(args),
        runtime=common.encoder_runtime(args))
    run = evaluate(args.bags, settings, common.progress(args))  # prints the report
    common.print_recordings(run.recordings)
    return run.exit_status

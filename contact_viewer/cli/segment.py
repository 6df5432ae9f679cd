"""``contact-viewer segment DIR_OR_BAGS...``: automatic intervals into label files, in batch
(``commands.segment.segment_bags``; see ``commands.segment_batch`` for what new / unchanged /
updated / kept / error mean).

A summary table goes to stdout (with ``--json`` the per-bag documents instead); progress
goes to stderr: a bar on a terminal, one line per bag otherwise.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from contact_viewer import stopping
from contact_viewer.cli import common

NAMES = ("segment",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "segment", help="segment bags (or folders of bags) into their label files",
        description="Run the paper's segmentation on each bag's audio and write the bag's "
                    "label file (atomically; the previous version is kept as .bak). Label "
                    "files with manual edits are kept unless --force. Folders are searched "
                    "recursively for .bag, .mcap, .db3 and ROS 2 bag folders. Times are "
                    "seconds from the bag's first message. Exit status: 0, or the highest "
                    "of the failed bags' error codes.")
    p.add_argument("bags", nargs="+", type=Path, metavar="DIR_OR_BAG")
    p.add_argument("--json", action="store_true",
                   help="print JSON: one object for one bag, else a list (failed bags as "
                        "{bag, status: error, error, exit_code})")
    p.add_argument("--force", action="store_true",
                   help="overwrite label files that hold manual edits (old file kept as .bak)")
    p.add_argument("--no-write", action="store_true",
                   help="write no label file; report what would change")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="list every bag's intervals (the default for a single bag)")
    g = p.add_argument_group("force sensor (a second opinion)")
    g.add_argument("--force-threshold", type=float, metavar="N",
                   help="force contact above N newtons (bias-free |F|; default: automatic, "
                        "median + 5 MAD, at least 0.2 N)")
    g.add_argument("--min-disagreement", type=float, metavar="S",
                   help="ignore force/audio disagreements shorter than S seconds "
                        "(default 0.2)")
    common.add_executor_options(p, jobs_alias=True)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.segment import (
        SegmentSettings,
        intervals_text,
        segment_bags,
        summary_table,
    )
    from contact_viewer.session.analysis import DEFAULT_MIN_DISAGREEMENT_S, ForceSettings

    min_dis = args.min_disagreement if args.min_disagreement is not None else \
        DEFAULT_MIN_DISAGREEMENT_S
    settings = SegmentSettings(
        session=common.bag_settings(args), executor=common.executor_settings(args),
        overwrite=args.force,
        write=not args.no_write,
        force=ForceSettings(threshold_n=args.force_threshold, min_disagreement_s=min_dis))
    run = segment_bags(args.bags, settings,
                       common.progress(args, lines=True, warnings=not args.json))
    finished = run.results
    if args.json:
        docs = [r.document if r.document is not None else
                {"bag": str(r.bag), "status": "error", "error": r.error,
                 "exit_code": r.exit_code} for r in finished]
        if run.single:
            if finished and finished[0].document is not None:
                print(json.dumps(finished[0].document, indent=2))
        elif docs or not run.failures:
            print(json.dumps(docs, indent=2))
    else:
        for r in finished:
            if r.status != "error" and (run.single or args.verbose):
                print(intervals_text(r))
        if finished:
            print(summary_table(finished, dry_run=args.no_write))
    if run.interrupted:
        common.error(f"{stopping.reason()} after {len(finished)} of {run.n_bags} bags; every label "
                     "file written is complete (atomic writes)")
    return run.exit_status

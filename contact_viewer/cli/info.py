"""``contact-viewer info BAG...``: topics, rates, roles and the decoded audio format."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from contact_viewer.cli import common

NAMES = ("info",)


def register(sub: Any) -> None:
    p = sub.add_parser("info", help="print topics, rates, roles and the decoded audio format")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                   help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3; any other folder: every "
                        "bag found in it (recursively)")
    p.add_argument("--json", action="store_true",
                   help="print JSON (one object per bag, a list for several bags)")
    p.add_argument("--label", help="class of the bag (default: from the file name)")
    common.add_read_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.bag.discover import find_bags, is_ros2_folder
    from contact_viewer.segments.classes import class_from_filename
    from contact_viewer.streams.read import read_bag
    from contact_viewer.streams.summary import bag_summary, format_summary

    config = common.load_app_config(args)
    read = common.read_options(args, config)
    summaries: list[dict[str, Any]] = []

    def one(bag: Path) -> None:
        data = read_bag(bag, read)
        summary = bag_summary(data, args.label or class_from_filename(bag))
        summaries.append(summary)
        if not args.json:
            print(format_summary(summary))
            print()

    bags, problems = find_bags(args.bags)
    status = 0
    for problem in problems:
        common.error(str(problem))
        status = max(status, problem.exit_code)
    # One bag named (not found in a folder): one object; otherwise a list.
    single = len(args.bags) == 1 and len(bags) == 1 and (
        not args.bags[0].is_dir() or is_ros2_folder(args.bags[0]))
    status = max(status, common.for_each_bag(bags, args, one))
    if args.json and summaries:
        print(json.dumps(summaries[0] if single else summaries, indent=2))
    return status

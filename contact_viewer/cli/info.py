"""``contact-viewer info BAG...``: topics, rates, roles and the decoded audio format
(``commands.info.bag_info``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("info",)


def register(sub: common.Subcommands) -> None:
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
    from contact_viewer.commands.info import InfoSettings, bag_info
    from contact_viewer.streams.summary import format_summary

    config = common.load_app_config(args)
    settings = InfoSettings(read=common.read_options(args, config), label=args.label)
    result = bag_info(args.bags, settings, common.progress(args))
    if args.json:
        if result.summaries:
            print(json.dumps(result.summaries[0] if result.single else result.summaries,
                             indent=2))
    else:
        for summary in result.summaries:
            print(format_summary(summary))
            print()
    return result.exit_status

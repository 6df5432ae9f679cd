"""``contact-viewer tune BAG``: live threshold tuning and interval editing in the viewer.

The options become ``commands.tune.TuneSettings``; ``commands.tune.open_tune`` starts the
viewer (by default a native one on a known port, 127.0.0.1 unless ``--bind``, headless when
there is no display; or a running viewer, ``--connect URL``; or none, ``--save OUT.rrd``)
and reads the bag into it. Commands then come from stdin (``contact_viewer.cli.tune_ui``,
``contact_viewer.cli.tune_commands``); every change re-segments, logs the new generation of
thresholds and intervals on entities of its own, sends the layout that shows it (the
previous one dimmed beside it) and saves the label file atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("tune",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "tune", help="tune the thresholds and edit intervals live in the viewer",
        description="Open a bag in the viewer and tune the segmentation thresholds and edit its "
                    "intervals from the terminal: commands on stdin (set, step, preset, split, "
                    "delete, merge, start, end, relabel, flip, undo, redo, goto, save, quit; "
                    "`help` lists them), single keys on a terminal. Edits act at the viewer's "
                    "time cursor. Every change is saved to the label file at once.")
    p.add_argument("bag", type=Path, metavar="BAG", help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3")
    g = p.add_argument_group("viewer (default: start the native viewer; headless without a display)")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--connect", metavar="URL",
                      help="use a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    mode.add_argument("--headless", action="store_true",
                      help="start the viewer headless even when there is a display")
    mode.add_argument("--save", type=Path, metavar="OUT.rrd",
                      help="no viewer: write the recording to OUT.rrd; the time cursor is the "
                           "last goto")
    g.add_argument("--bind", default="127.0.0.1",
                   help="address the started viewer listens on (default 127.0.0.1)")
    g.add_argument("--port", type=int, help="gRPC port of the started viewer (default: a free one)")
    g.add_argument("--blueprint", default="audio",
                   help="layout name: audio or default (default: audio); tune sends it again "
                        "after every change, showing the current and the previous generation")
    g.add_argument("--all-frames", action="store_true",
                   help="send the viewer every camera frame (by default a long take's are "
                        "thinned to 256 MiB, evenly over the take: a viewer holds every frame "
                        "it is sent; --save keeps every frame)")
    p.add_argument("--user", help="name recorded with each edit (default: the login name)")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.cli.tune_commands import TuneCommands
    from contact_viewer.cli.tune_ui import run_ui
    from contact_viewer.commands.tune import TuneSettings, TuneViewer, open_tune

    settings = TuneSettings(
        bags=common.bag_settings(args),
        viewer=TuneViewer(connect=args.connect, headless=args.headless, save=args.save,
                          bind=args.bind, port=args.port, blueprint=args.blueprint,
                          all_frames=args.all_frames),
        user=args.user,
        explicit={k: getattr(args, k) for k in common.PARAM_FLAGS
                  if getattr(args, k, None) is not None})
    with open_tune(args.bag, settings, progress=common.progress(args)) as run:
        commands = TuneCommands(run.live)
        if run.pending:  # the label file's parameters win, unless given on the command line
            outcome = commands.set_params(run.pending)
            if outcome.ok:
                print(outcome.message, flush=True)
            else:
                common.warn(outcome.message)
        return run_ui(commands, ready=f"ready: {commands.status_line()}\n"
                                      "(type help for the commands)")

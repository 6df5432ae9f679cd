"""``contact-viewer annotate BAG``: the viewer with sliders and buttons, in one local page.

The options become ``commands.annotate.AnnotateSettings``; ``commands.annotate.open_annotate``
serves the page on 127.0.0.1 (a random token in its URL), which is printed and opened in the
default browser (unless ``--no-browser``); the bag is then read into the page's viewer and
edited there with the same session as ``tune``. Ctrl-C or SIGTERM stops the server; every
change was saved to the label file when it was made.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from contact_viewer import stopping
from contact_viewer.cli import common

if TYPE_CHECKING:
    from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings
    from contact_viewer.commands.progress import Progress

NAMES = ("annotate",)

#: Seconds a page is given to fetch the message of a bag that cannot be read.
ERROR_GRACE_S = 10.0


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser(
        "annotate", help="tune thresholds and edit intervals in a local web page",
        description="Serve a local page (127.0.0.1, a token in its URL) with the Rerun web "
                    "viewer of a bag and, beside it, sliders for the segmentation parameters, "
                    "buttons and keys (those of `tune`) for split, merge, relabel, delete, "
                    "start, end, flip, undo, redo and save at the viewer's time cursor. Every "
                    "change is saved to the label file at once. A second annotate of the same "
                    "bag is read-only. A folder (or several bags) opens the dataset page: a "
                    "table of every bag (class, embodiment, duration, contacts, label-file "
                    "state, warnings, audio-force disagreement, reviewed, model errors with "
                    "--evaluation or --model), sortable and filterable, with a 'review first' "
                    "order; a click opens the bag's editing page, n / p the next and previous bag.")
    p.add_argument("bags", type=Path, nargs="+", metavar="BAG_OR_DIR",
                   help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3; a folder of bags (or "
                        "several bags): the dataset page")
    p.add_argument("--evaluation", type=Path, metavar="DIR",
                   help="an evaluation folder (contact-viewer evaluate --out DIR): the "
                        "dataset page shows each trial's errors and a table of every error; "
                        "a bag opened from it shows the prediction and error lanes")
    p.add_argument("--model", type=Path, metavar="DIR",
                   help="a trained model: evaluated on the bags first (as evaluate "
                        "--no-viewer, into a folder beside the labels), then shown as "
                        "--evaluation")
    p.add_argument("--port", type=int, default=0, help="the page's port (default: a free one)")
    p.add_argument("--grpc-port", type=int,
                   help="the recording's gRPC port on 127.0.0.1 (default: a free one)")
    p.add_argument("--no-browser", action="store_true",
                   help="print the page's URL only, do not open a browser")
    p.add_argument("--blueprint", default="audio", help="layout name: audio or default")
    p.add_argument("--user", help="name recorded with each edit (default: the login name)")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def _is_dataset(args: argparse.Namespace) -> bool:
    from contact_viewer.bag.discover import is_ros2_folder

    bags: list[Path] = args.bags
    return (len(bags) > 1 or args.evaluation is not None or args.model is not None
            or (bags[0].is_dir() and not is_ros2_folder(bags[0])))


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.annotate import AnnotateSettings, open_annotate
    from contact_viewer.errors import ContactViewerError

    settings = AnnotateSettings(
        bags=common.bag_settings(args), port=args.port, grpc_port=args.grpc_port,
        blueprint=args.blueprint, user=args.user,
        explicit={k: getattr(args, k) for k in common.PARAM_FLAGS
                  if getattr(args, k, None) is not None})
    progress = common.progress(args)
    if _is_dataset(args):
        return _run_dataset(args, settings, progress)
    args.bag = args.bags[0]
    run = None
    try:
        run = open_annotate(args.bag, settings)
        print(f"annotate {args.bag}: open {run.url}", flush=True)
        if run.read_only:
            common.warn(f"read-only: {run.read_only}")
        if not args.no_browser:
            import webbrowser

            threading.Thread(target=webbrowser.open, args=(run.url,), daemon=True).start()
        try:
            run.load(progress)
        except ContactViewerError as err:
            common.error(str(err))
            if not args.no_browser or run.page.pages_seen:
                run.page.wait_error_seen(ERROR_GRACE_S)
                time.sleep(0.3)  # the answer leaves the socket
            return err.exit_code
        print(f"ready: labels in {run.page.label_path}; Ctrl-C stops", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (contact_viewer.stopping)
        return _stopped(run, stopping.exit_status(), stopping.reason())
    finally:
        if run is not None:
            run.close()


def _run_dataset(args: argparse.Namespace, settings: AnnotateSettings, progress: Progress
                 ) -> int:
    from contact_viewer.commands.annotate_dataset import open_dataset

    run = None
    try:
        run = open_dataset(args.bags, settings, evaluation=args.evaluation, model=args.model,
                           progress=progress)
        names = " ".join(str(b) for b in args.bags)
        print(f"annotate {names}: open {run.url}", flush=True)
        if not args.no_browser:
            import webbrowser

            threading.Thread(target=webbrowser.open, args=(run.url,), daemon=True).start()
        print(f"ready: {len(run.bags)} bags; Ctrl-C stops", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (contact_viewer.stopping)
        print(f"{stopping.reason()}; every change was saved in the label files when it was "
              "made", flush=True)
        return stopping.exit_status()
    finally:
        if run is not None:
            run.close()


def _stopped(run: AnnotateRun | None, status: int, why: str) -> int:
    if run is not None and run.page.label_path is not None and run.read_only is None:
        print(f"{why}; labels saved in {run.page.label_path}", file=sys.stdout, flush=True)
    else:
        print(why, file=sys.stdout, flush=True)
    return status

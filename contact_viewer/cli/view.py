"""``contact-viewer [view] BAG...``: bags into Rerun, one recording each
(``commands.view.view_bags``)."""

from __future__ import annotations

import argparse
import gc
import sys
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("view",)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser("view", help="open bags in Rerun (the default command)",
                       description="Stream camera, waveform, envelope and thresholds, mel "
                                   "spectrogram, force and contact intervals of each bag into "
                                   "a Rerun recording, on the bag_seconds timeline (seconds from "
                                   "the bag's first message) and bag_time (its wall clock).")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                   help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3; any other folder opens "
                        "every bag found in it (recursively)")
    common.add_output_options(p)
    p.add_argument("--at", type=float, metavar="T",
                   help="open with the time cursor at T seconds from the bag's first message "
                        "(the bag_seconds timeline; as evaluate's reports name an error's time)")
    p.add_argument("--model", type=Path, metavar="DIR",
                   help="also show this trained model's predictions: predicted-class lane, "
                        "class probabilities, and where it disagrees with the intervals")
    common.add_device_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


class _NoPandas:
    """An import finder that answers ``pandas`` as not installed (ModuleNotFoundError)."""

    @staticmethod
    def find_spec(name: str, path: object = None, target: object = None) -> None:
        if name == "pandas" or name.startswith("pandas."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


def keep_pandas_out() -> None:
    """Make pandas look not installed in this process, unless it is imported already.

    pyarrow imports pandas, when it is installed (``rerun-sdk[catalog]``, dask), at its first
    conversion of a Python list, which Rerun's logging makes: about 0.4 s of CPU at every
    start of ``view``, which never uses it (pyarrow and Rerun work without pandas, as on a
    plain install). ``main()`` calls this only when the process is the command (reading
    ``sys.argv``): a caller of the library, or of ``main(argv)``, keeps its pandas. Not with
    ``--model``: torch's ``_dynamo`` (imported by transformers and timm) calls
    ``importlib.util.find_spec("pandas")``, which this finder makes raise.
    """
    if "pandas" not in sys.modules and _NoPandas not in sys.meta_path:
        sys.meta_path.insert(0, _NoPandas)


def import_view_path() -> None:
    """Import what the view of a bag runs (Rerun, rosbags, the viewer's modules) with the
    cyclic garbage collector off, then turn it back on with those objects frozen out of it.

    For the command's process only: the imports create ~70,000 objects and hardly any garbage
    (a few thousand objects), and the collections they trigger cost ~0.05 s of CPU in
    ``import rerun`` alone. Frozen, the module-level objects (alive until the process ends
    anyway) are not walked again by the collections while the bag is logged; garbage made
    from then on is collected as before, so a long bag's memory does not grow from it.
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        import rosbags.highlevel  # noqa: F401

        import contact_viewer.commands.view
        import contact_viewer.streams.read
        import contact_viewer.viewer.bag_view
        import contact_viewer.viewer.layout
        import contact_viewer.viewer.sinks  # noqa: F401
    finally:
        if was_enabled:
            gc.enable()
    gc.freeze()


def skip_collections_at_exit() -> None:
    """Leave every object that exists now out of the cyclic garbage collector (``gc.freeze``).

    For the command's process only, once the command is done and the process ends: the
    interpreter's collections at exit would walk every object the imports made (Rerun's,
    pyarrow's and numpy's classes and functions), ~0.1 s of CPU of the 15 s bag's
    ``view --save`` (about a third of what it adds to ``import rerun``). What the command
    wrote is not touched: Rerun's exit handler still flushes and closes the recording, exit
    handlers and ``weakref.finalize`` callbacks still run, objects are still freed.
    """
    gc.freeze()


def run(args: argparse.Namespace) -> int:
    """Open the bags named, and every bag in the folders named (as ``segment`` finds them)."""
    from contact_viewer.commands.view import ViewCommandSettings, view_bags

    settings = ViewCommandSettings(output=common.viewer_output(args),
                                   session=common.bag_settings(args), model=args.model,
                                   runtime=common.encoder_runtime(args), at_s=args.at)
    result = view_bags(args.bags, settings, common.progress(args))
    common.print_recordings(result.recordings)
    return result.exit_status

"""``contact-viewer``: the command line, a shell over the library's commands.

Each subcommand lives in its own module with ``register(subparsers)`` and ``run(args)``, which
turns the options into a command's settings (``contact_viewer.commands``), calls it and prints
what it returns; ``common`` holds the options and settings several share and ``run_guarded``.
Two modules are more than argument parsing: ``tune_commands`` is tune's command interpreter
(``set PARAM VALUE``, ``undo``, ...) and ``tune_ui`` its terminal UI. ``contact-viewer BAG...``
is short for ``contact-viewer view BAG...``. Errors of the library (ContactViewerError) become
one line on stderr and an exit status; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from contact_viewer import stopping
from contact_viewer.cli import (
    annotate,
    dataset,
    demo,
    embed,
    evaluate,
    info,
    labels,
    segment,
    train,
    tune,
    view,
)
from contact_viewer.version import __version__

__all__ = ["BROKEN_PIPE_STATUS", "COMMANDS", "build_parser", "main"]

COMMANDS = (view, info, segment, demo, labels, dataset, tune, annotate, train, evaluate,
            embed)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="contact-viewer",
        description="Inspect and annotate contact-microphone ROS bags in Rerun. "
                    "`contact-viewer BAG...` opens bags (same as `contact-viewer view BAG...`).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def _with_default_command(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    commands = {name for module in COMMANDS for name in module.NAMES}
    first = next((a for a in argv if not a.startswith("-")), None)
    if first is not None and first not in commands:
        return ["view", *argv]
    return argv


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 1 failure, 2 unusable input, 130 after
    Ctrl-C, 143 after SIGTERM, ...)."""
    # SIGTERM unwinds like Ctrl-C, so servers are stopped and no write is left half-done;
    # whatever does not stop in time is ended by the watchdog (contact_viewer.stopping).
    with stopping.handling():
        parser = build_parser()
        args_list = _with_default_command(list(sys.argv[1:] if argv is None else argv), parser)
        args = parser.parse_args(args_list)
        if args.command is None:
            parser.print_help()
            return 2
        own_view = argv is None and args.command in view.NAMES  # this process is the command
        if own_view:
            if args.model is None:  # a model's torch, timm, transformers look pandas up
                view.keep_pandas_out()
            view.import_view_path()
        from contact_viewer.cli.common import run_guarded

        try:
            return run_guarded(args.func, args)
        except BrokenPipeError:
            return _reader_went_away()
        finally:
            if own_view:
                view.skip_collections_at_exit()  # the process ends now


#: Exit status when the reader of standard output closed it (``contact-viewer info BAG | head``):
#: 128 + SIGPIPE, what a shell reports for a command ended by the broken pipe.
BROKEN_PIPE_STATUS = 141


def _reader_went_away() -> int:
    """Standard output's reader left early: not an error of ours, and no traceback. Point
    stdout at /dev/null so the interpreter's final flush of the dead pipe does not fail too
    (the Python documentation's advice for SIGPIPE)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return BROKEN_PIPE_STATUS


if __name__ == "__main__":
    sys.exit(main())

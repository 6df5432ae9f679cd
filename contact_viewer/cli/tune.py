"""``contact-viewer tune BAG``: live threshold tuning and interval editing in the viewer.

The bag is read once into a recording shown in a viewer: by default a native viewer started
on a known port (127.0.0.1 unless ``--bind``), headless when there is no display; or a
running viewer (``--connect URL``); or none (``--save OUT.rrd``). Commands come from stdin
(see ``contact_viewer.cli.tune_ui``, ``contact_viewer.cli.tune_commands``); every change
re-segments, logs the new generation of thresholds and intervals on entities of its own,
sends the layout that shows it (the previous one dimmed beside it) and saves the label file
atomically (``contact_viewer.viewer.tune``).
"""

from __future__ import annotations

import argparse
import uuid
from pathlib import Path
from typing import Any

from contact_viewer.cli import common

NAMES = ("tune",)


def register(sub: Any) -> None:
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
    p.add_argument("--user", help="name recorded with each edit (default: the login name)")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.cli.tune_ui import TerminatedError, sigterm_ends_session

    try:
        with sigterm_ends_session():
            return _run(args)
    except TerminatedError:
        common.error("terminated")
        return 143


def _run(args: argparse.Namespace) -> int:
    import rerun as rr

    from contact_viewer.bag.open import check_path
    from contact_viewer.cli.tune_commands import TuneCommands
    from contact_viewer.cli.tune_ui import run_ui
    from contact_viewer.errors import ViewerError
    from contact_viewer.session.settings import SessionSettings
    from contact_viewer.viewer import paths
    from contact_viewer.viewer.process import ViewerProcess, connect_client
    from contact_viewer.viewer.sinks import has_display
    from contact_viewer.viewer.tune import open_live_tune

    bag: Path = args.bag
    check_path(bag)
    config = common.load_app_config(args)
    settings = SessionSettings(read=common.read_options(args, config),
                               analysis=common.analysis_settings(args, config, bag),
                               labels_dir=args.labels_dir)
    explicit = {k: getattr(args, k) for k in common.PARAM_FLAGS if getattr(args, k, None) is not None}
    layout = TuneLayout(args.blueprint)  # a bad name fails before any work

    rec = rr.RecordingStream(paths.APP_ID, recording_id=f"tune-{uuid.uuid4()}")
    viewer: ViewerProcess | None = None
    client: Any = None
    try:
        if args.save is not None:
            args.save.parent.mkdir(parents=True, exist_ok=True)
            rec.save(args.save)
            print(f"no viewer: recording to {args.save}; the time cursor is the last goto",
                  flush=True)
        elif args.connect:
            client = connect_client(args.connect, timeout_s=15.0)
            rec.connect_grpc(args.connect)
            print(f"viewer at {args.connect}", flush=True)
        else:
            headless = args.headless or not has_display()
            if headless and not args.headless:
                print("no display (DISPLAY and WAYLAND_DISPLAY are unset): starting the viewer "
                      "headless; connect to it with `rerun --connect URL` to look", flush=True)
            try:
                viewer = ViewerProcess(headless=headless, bind=args.bind, port=args.port,
                                       detach=not headless).start()
            except ViewerError as err:
                if not headless:
                    raise
                common.warn(f"{err}; tuning without a viewer (the time cursor is the last goto)")
                rec.memory_recording()
            else:
                client = viewer.client
                rec.connect_grpc(viewer.url)
                kind = "headless viewer" if headless else "viewer"
                print(f"{kind} at {viewer.url} (pid {viewer.pid})", flush=True)
        rec.send_recording_name(f"{bag.name} (tune)")
        rec.set_log_time_enabled(False)

        live = open_live_tune(bag, rec, settings=settings, user=args.user, client=client,
                              on_roles=lambda roles: layout.send_first(rec, roles),
                              layout=layout)
        commands = TuneCommands(live)
        try:
            for w in live.session.warnings:  # reading, analysis, the label file's check
                common.warn(w)
            for note in live.notes:
                print(note, flush=True)
            session = live.session
            changed = {k: v for k, v in explicit.items() if getattr(session.params, k) != v}
            if changed:  # the label file's parameters win, unless given on the command line
                outcome = commands.set_params(changed)
                if outcome.ok:
                    print(outcome.message, flush=True)
                else:
                    common.warn(outcome.message)
            return run_ui(commands, ready=f"ready: {commands.status_line()}\n"
                                          "(type help for the commands)")
        finally:
            commands.close()
    finally:
        rec.flush(timeout_sec=5.0)
        rec.disconnect()
        if viewer is not None:
            viewer.close()


class TuneLayout:
    """The layout ``name`` for ``tune``, made for the generations shown (``blueprints.build(...,
    tune=...)``); a ``viewer.generations.LayoutMaker``.

    Raises:
        ConfigError: ``name`` is not a layout name (a ``.rbl`` file cannot show the current
            generation: tune sends its layout again after every change).
    """

    def __init__(self, name: str) -> None:
        import blueprints
        from contact_viewer.errors import ConfigError

        if name not in blueprints.LAYOUTS:
            why = (" (tune sends its layout again after every change, to show the current "
                   "generation of thresholds and intervals; a .rbl file cannot do that)"
                   if name.endswith(".rbl") else "")
            raise ConfigError(f"unknown blueprint {name!r} for tune; known: "
                              f"{', '.join(blueprints.LAYOUTS)}{why}")
        self.name = name
        self.cameras: list[str] = []

    def send_first(self, rec: Any, roles: Any) -> None:
        """A roles sink: the layout for the bag's cameras, sent before the bag is read."""
        from contact_viewer.viewer import paths

        self.cameras = [paths.camera(t) for t in roles.cameras]
        rec.send_blueprint(self(0, None), make_active=True, make_default=True)

    def __call__(self, current: int, previous: int | None) -> Any:
        import blueprints

        return blueprints.build(self.name, self.cameras,
                                tune=blueprints.TuneGenerations(current, previous))

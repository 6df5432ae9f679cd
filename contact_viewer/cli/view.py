"""``contact-viewer [view] BAG...``: bags into Rerun, one recording each."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from contact_viewer.cli import common

NAMES = ("view",)


def register(sub: Any) -> None:
    p = sub.add_parser("view", help="open bags in Rerun (the default command)",
                       description="Stream camera, waveform, envelope and thresholds, mel "
                                   "spectrogram, force and contact intervals of each bag into "
                                   "a Rerun recording on the bag_time timeline.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                   help="ROS 1 .bag, ROS 2 bag folder, .mcap or .db3; any other folder opens "
                        "every bag found in it (recursively)")
    add_output_options(p)
    p.add_argument("--model", type=Path, metavar="DIR",
                   help="also show this trained model's predictions: predicted-class lane, "
                        "class probabilities, and where it disagrees with the intervals")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def add_output_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("output (default: spawn the native viewer)")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--save", type=Path, metavar="OUT.rrd",
                      help="write an .rrd (a folder of them for several bags)")
    mode.add_argument("--serve", action="store_true",
                      help="serve a web viewer (bound to --bind, 127.0.0.1 by default)")
    mode.add_argument("--connect", metavar="URL",
                      help="send to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    g.add_argument("--bind", default="127.0.0.1", help="address for --serve (default 127.0.0.1)")
    g.add_argument("--port", type=int, default=9876,
                   help="gRPC port of the viewer started (or already running there) or of "
                        "--serve (default 9876)")
    g.add_argument("--web-port", type=int, default=9090, help="web viewer port for --serve")
    g.add_argument("--blueprint", default="default",
                   help="layout name (default, audio) or a .rbl file")
    g.add_argument("--raw-images", action="store_true",
                   help="log raw frames uncompressed (default: JPEG, quality 85)")


def output_from_args(args: argparse.Namespace) -> Any:
    from contact_viewer.viewer.sinks import Output

    if args.save is not None:
        return Output(mode="save", save_path=args.save)
    if args.serve:
        return Output(mode="serve", bind=args.bind, grpc_port=args.port, web_port=args.web_port)
    if args.connect:
        return Output(mode="connect", url=args.connect)
    return Output(mode="spawn", grpc_port=args.port)


def resolve_blueprint(name: str, cameras: list[str], *, model: bool = False) -> Any:
    """A layout by name, or None for a .rbl file (sent separately, see send_blueprint_file)."""
    import blueprints
    from contact_viewer.errors import ConfigError

    if name.endswith(".rbl"):
        if not Path(name).is_file():
            raise ConfigError("blueprint file not found", path=name)
        return None
    try:
        return blueprints.build(name, cameras, model=model)
    except KeyError:
        raise ConfigError(f"unknown blueprint {name!r}; known: "
                          f"{', '.join(blueprints.LAYOUTS)} or a .rbl file") from None


def model_hook(args: argparse.Namespace) -> Any:
    """The ``--model`` to show (a ``viewer.predictions.ModelHook``), or None; loading it
    checks the directory before any bag is read."""
    if getattr(args, "model", None) is None:
        return None
    from contact_viewer.model import ModelCache, load_model
    from contact_viewer.segments.classes import CLASSES
    from contact_viewer.viewer.predictions import ModelHook

    return ModelHook(model=load_model(args.model, classes=CLASSES), cache=ModelCache())


def layout_sender(rec: Any, blueprint: str, *, model: bool = False) -> Callable[[Any], None]:
    """A ``roles_sink`` that sends the layout ``blueprint`` (a name or a .rbl file) for the
    bag's cameras, once the reader knows them."""
    from contact_viewer.viewer import paths

    def send_layout(roles: Any) -> None:
        cameras = [paths.camera(t) for t in roles.cameras]
        layout = resolve_blueprint(blueprint, cameras, model=model)
        if layout is None:
            rec.log_file_from_path(Path(blueprint))
        else:
            rec.send_blueprint(layout, make_active=True, make_default=True)

    return send_layout


def view_bags(bags: list[Path], args: argparse.Namespace) -> int:
    """Open each bag in its own recording; failures are reported, the other bags still open."""
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.errors import BagError, LabelFileError
    from contact_viewer.session.label_file import StoredLabels, read_bag_labels
    from contact_viewer.viewer.bag_view import ViewSettings, log_bag
    from contact_viewer.viewer.sinks import Sinks

    config = common.load_app_config(args)
    read = common.read_options(args, config)
    hook = model_hook(args)
    resolve_blueprint(args.blueprint, [])  # a bad name fails before any work
    sinks = Sinks(output_from_args(args), len(bags))  # a server or viewer that cannot start fails here

    def one(bag: Path) -> None:
        started = time.perf_counter()
        check_path(bag)
        fp = fingerprint(bag)
        labels = None
        try:
            label_file, doc = read_bag_labels(bag, fp, args.labels_dir)
        except LabelFileError as err:
            common.warn(f"{err}; showing the automatic intervals (the file is left as it is)")
            doc = None
        if doc is not None:
            labels = StoredLabels(label_file, doc)  # checked against the reading by log_bag
            print(f"{bag}: intervals from {label_file}")
        settings = ViewSettings(read=read, analysis=common.analysis_settings(args, config, bag),
                                raw_images=args.raw_images, labels=labels)
        resolve_blueprint(args.blueprint, [])  # a bad name fails before any work
        rec = sinks.open(bag, fp.recording_id, None)

        send_layout = layout_sender(rec, args.blueprint, model=hook is not None)
        try:
            view = log_bag(bag, rec, settings, on_roles=send_layout, model=hook)
        except BagError:
            rec.disconnect()
            if sinks.saved and sinks.saved[-1].exists():
                sinks.saved.pop().unlink()  # no half-empty .rrd for a bag that failed
            raise
        finally:
            rec.flush()
        for w in [*view.data.warnings, *view.analysis.warnings,
                  *(view.labels.warnings if view.labels else ())]:
            common.warn(w)
        shown = view.labels.segments if view.labels else view.analysis.segments
        n_contact = sum(s.contact for s in shown)
        where = f" -> {sinks.saved[-1]}" if sinks.output.mode == "save" else ""
        print(f"{bag}: {view.data.duration_s:.1f} s, {view.frames_logged} frames, "
              f"{n_contact} contact intervals ({view.analysis.label}) in "
              f"{time.perf_counter() - started:.2f} s{where}")
        if view.predictions is not None:
            p = view.predictions
            m = p.metrics()
            print(f"{bag}: model: {len(p)} windows, {int(p.errors().sum())} disagree with the "
                  f"intervals ({m.n} labelled, accuracy {m.accuracy:.2f})"
                  + (" [cached]" if p.from_cache else ""))

    try:
        for note in sinks.notes:
            common.warn(note)
        sinks.notes.clear()
        status = common.for_each_bag(bags, args, one)
        finish_outputs(sinks)
    finally:
        sinks.close()  # also on Ctrl-C / SIGTERM at any point: never leave the server behind
    return status


def finish_outputs(sinks: Any) -> None:
    """Say where the recordings went; when serving, keep serving until Ctrl-C / SIGTERM.

    Callers still ``sinks.close()`` in a ``finally``, so an interrupt at any point (also
    before this) stops a server the command started.
    """
    if sinks.serving is not None:
        print(sinks.serving, flush=True)
    if sinks.output.mode == "serve":
        print("press Ctrl-C to stop serving", flush=True)
        sinks.wait_and_close()
    for path in sinks.saved:
        print(f"saved {path}; open it with: rerun {path}")


def run(args: argparse.Namespace) -> int:
    """Open the bags named, and every bag in the folders named (as ``segment`` finds them)."""
    from contact_viewer.bag.discover import find_bags

    bags, problems = find_bags(args.bags)
    status = 0
    for problem in problems:
        common.error(str(problem))
        status = max(status, problem.exit_code)
    if not bags:
        return status
    return max(status, view_bags(bags, args))

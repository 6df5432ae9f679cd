"""``contact-viewer evaluate BAGS... --model DIR``: metrics of a trained model, and the viewer.

Every window of every bag is predicted (see ``contact_viewer.model.bagpass`` for windows,
truth and the cache) and compared with its truth: per-class precision / recall / F1, macro
F1 over the model's classes, binary contact F1 (the paper's Tables I and II), confusion
matrices, and a per-trial table, printed on stdout. ``--out DIR`` writes them as files (see
``contact_viewer.model.report``). Unless ``--no-viewer``, each bag opens as its own
recording (the normal view plus the model's lanes) with a summary recording beside them;
``--save DIR`` writes those recordings as ``DIR/<bag>.rrd`` and ``DIR/evaluation.rrd``.

Nothing is overwritten silently: when a recording (``--save DIR``, or the current folder
when there is no display) or a report file (``--out DIR``) already exists, evaluate stops
before any work, naming the files; ``--overwrite`` replaces them. A bag none of whose
windows is labelled (its intervals miss the decoded audio, carry no class of the model, or
come from a label file made from another reading) is an error naming the cause, not a
trial scored 0: it is left out of the metrics and the exit status is non-zero.

Model directory problems (missing, incomplete, other classes, another window length than
``--window``) are reported before any bag is read, exit status 4.

A bag whose fingerprint the model directory's ``training.json`` lists as a training or
validation bag is named in a warning (its figures are no test of the model) and marked in
``report.json``; ``--strict`` refuses to evaluate such bags (exit status 4).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import traceback
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from contact_viewer.cli import common, view

if TYPE_CHECKING:
    from contact_viewer.errors import ContactViewerError
    from contact_viewer.model.bagpass import BagPredictions

NAMES = ("evaluate",)
SUMMARY_NAME = "evaluation"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "evaluate", help="metrics of a trained model on labelled bags, shown in the viewer",
        description="Predict every window of each bag with a trained model and compare with "
                    "the truth (the label file's intervals, else the automatic segmentation). "
                    "Prints per-class precision/recall/F1, macro F1, binary contact F1, "
                    "confusion matrices and a per-trial table; --out writes predictions.csv, "
                    "report.json, report.md and confusion pictures. Opens one recording per "
                    "bag plus a summary (or --save DIR, or --no-viewer). Folders are searched "
                    "for bags recursively.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG_OR_DIR")
    p.add_argument("--model", type=Path, required=True, metavar="DIR", help="model directory")
    p.add_argument("--out", "-o", type=Path, metavar="REPORT_DIR",
                   help="write predictions.csv, report.json, report.md, confusion*.png here")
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
    from contact_viewer.cli.train import add_encoder_options, add_window_rule_option

    add_window_rule_option(p, "the windows scored")
    add_encoder_options(p)
    g = p.add_argument_group("viewer")
    g.add_argument("--no-viewer", action="store_true",
                   help="metrics and files only: open no recording (frames are not read)")
    view.add_output_options(p)
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


class Progress:
    """A progress bar on stderr, drawn only when stderr is a terminal.

    Notes (per-bag lines, warnings) go to stdout (``note``) without breaking the bar.
    """

    def __init__(self, total: int, verb: str, stream: IO[str] | None = None) -> None:
        self.total = total
        self.verb = verb
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() and total > 1
        self._current = ""

    def start(self, bag: Path) -> None:
        self._current = bag.name
        self._draw()

    def advance(self) -> None:
        self.done += 1
        self._draw()

    def fail(self, bag: Path, err: ContactViewerError, args: argparse.Namespace) -> int:
        """Report a failed bag (one line; a traceback with --debug); returns its exit code."""
        self.clear()
        if getattr(args, "debug", False):
            traceback.print_exc()
        common.error(str(err) if err.path is not None else f"{bag}: {err}")
        self.advance()
        return err.exit_code

    def note(self, line: str) -> None:
        self.clear()
        print(line, flush=True)
        self._draw()

    def _draw(self) -> None:
        if not self.tty:
            return
        width = shutil.get_terminal_size((80, 24)).columns
        bar = 30
        filled = bar * self.done // max(self.total, 1)
        text = (f"{self.verb} [{'#' * filled}{'.' * (bar - filled)}] {self.done}/{self.total} "
                f"{self._current}")
        self.stream.write("\r\x1b[K" + text[: max(10, width - 1)])
        self.stream.flush()

    def clear(self) -> None:
        if self.tty:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def close(self) -> None:
        self.clear()


def find_bag_paths(paths: list[Path], args: argparse.Namespace) -> tuple[list[Path], int]:
    """Bags named or found in folders, and the exit status of folders holding none.

    Raises:
        BagError: no bag at all.
    """
    from contact_viewer.bag.discover import find_bags
    from contact_viewer.errors import BagError

    bags, problems = find_bags(paths)
    status = 0
    for problem in problems:
        common.error(str(problem))
        status = max(status, problem.exit_code)
    if not bags:
        raise BagError("no bags to work on")
    return bags, status


def load_model_checked(args: argparse.Namespace) -> Any:
    """The ``--model``, checked against the four classes and ``--window`` (ModelError)."""
    from contact_viewer.cli.train import encoder_overrides
    from contact_viewer.model import load_model
    from contact_viewer.segments.classes import CLASSES

    if args.window is not None and not args.window > 0:
        from contact_viewer.errors import ParameterError

        raise ParameterError(f"--window {args.window} must be > 0 seconds")
    return load_model(args.model, classes=CLASSES, window_s=args.window,
                      encoders=encoder_overrides(args) or None)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.errors import ConfigError, ContactViewerError, ParameterError

    if args.no_viewer and (args.save or args.serve or args.connect):
        raise ConfigError("--no-viewer opens no recording; leave out --save/--serve/--connect")
    if args.save is not None and args.save.suffix == ".rrd":
        raise ConfigError(f"--save {args.save}: evaluate writes several recordings (one per "
                          "bag and a summary); give a folder")
    if args.stride is not None and not args.stride > 0:
        raise ParameterError(f"--stride {args.stride} must be > 0 seconds")
    model = load_model_checked(args)  # every model-directory problem before any work
    bags, status = find_bag_paths(args.bags, args)
    training, seen = _seen_in_training(args, bags)

    from contact_viewer.model import ModelCache
    from contact_viewer.model.bagpass import PassSettings, predict_bag
    from contact_viewer.model.report import (
        build_report,
        describe_model,
        report_text,
        write_report,
    )

    config = common.load_app_config(args)
    read = common.read_options(args, config)
    cache = None if args.no_cache else ModelCache()
    sinks = None
    if not args.no_viewer:
        from contact_viewer.viewer.sinks import Sinks

        sinks = Sinks(view.output_from_args(args), len(bags) + 1)
        for n in sinks.notes:
            common.warn(n)
        sinks.notes.clear()

    try:
        _refuse_overwrite(args, bags, sinks)
        results: list[BagPredictions] = []
        failed: list[dict[str, str]] = []
        progress = Progress(len(bags), "evaluating")
        for bag in bags:
            progress.start(bag)
            try:
                settings = PassSettings(read=read, analysis=common.analysis_settings(args, config, bag),
                                        stride_s=args.stride, window_rule=args.window_rule)
                if sinks is None:
                    result = predict_bag(bag, model, settings=settings, labels_dir=args.labels_dir,
                                         cache=cache)
                else:
                    result = _view_trial(bag, model, settings, cache, sinks, args)
            except ContactViewerError as err:
                failed.append({"bag": str(bag), "error": str(err)})
                status = max(status, progress.fail(bag, err, args))
                continue
            for w in result.warnings:
                progress.note(f"contact-viewer: warning: {w if str(bag) in w else f'{bag}: {w}'}")
            if not any(t is not None for t in result.truth):
                unlabelled = _no_labelled_window(result, model)
                failed.append({"bag": str(bag), "error": str(unlabelled)})
                status = max(status, progress.fail(bag, unlabelled, args))
                continue
            results.append(result)
            progress.advance()
        progress.close()
        if not results:
            return status or 1

        report = build_report(results, describe_model(model, stride_s=args.stride), failed=failed,
                              training=training, seen_in_training=seen)
        print(report_text(report))
        if args.out is not None:
            for path in write_report(args.out, report):
                print(f"wrote {path}")
        if sinks is not None:
            from contact_viewer.viewer.predictions import log_summary, summary_blueprint

            rec = sinks.open(Path(SUMMARY_NAME), _summary_id(report), summary_blueprint())
            log_summary(rec, report)
            rec.flush()
            view.finish_outputs(sinks)
        return status
    finally:
        if sinks is not None:
            sinks.close()  # Ctrl-C / SIGTERM mid-run: stop a server we started


def _no_labelled_window(result: BagPredictions, model: Any) -> ContactViewerError:
    """The error for a bag none of whose windows is labelled, naming why (a LabelFileError
    when its truth came from a label file, else a ConfigError)."""
    from contact_viewer.errors import ConfigError, LabelFileError
    from contact_viewer.session.label_file import unlabelled_cause

    label_file = result.labels.path if result.labels is not None else result.label_file
    cause = unlabelled_cause(result.segments, result.reading, window_s=model.config.window_s,
                             classes=result.classes, labels=result.labels,
                             label_file=label_file)
    kind = LabelFileError if label_file is not None else ConfigError
    return kind(f"{cause}; nothing of it was scored", path=result.bag)


def _refuse_overwrite(args: argparse.Namespace, bags: list[Path], sinks: Any) -> None:
    """Refuse, before any work, to replace existing recordings or report files unless
    ``--overwrite`` (ConfigError naming them)."""
    from contact_viewer.errors import ConfigError
    from contact_viewer.model.report import REPORT_FILES

    existing: list[Path] = []
    if sinks is not None and sinks.output.mode == "save":
        from contact_viewer.viewer.sinks import rrd_path_for

        # The names Sinks.open gives (a second bag of the same name would get a tag).
        targets = [rrd_path_for(b, sinks.output, sinks.n_bags) for b in [*bags, Path(SUMMARY_NAME)]]
        existing += [t for t in dict.fromkeys(targets) if t.exists()]
    if args.out is not None:
        existing += [Path(args.out) / name for name in REPORT_FILES
                     if (Path(args.out) / name).exists()]
    if not existing:
        return
    if args.overwrite:
        common.warn(f"replacing {len(existing)} existing file(s) (--overwrite): "
                    + ", ".join(str(p) for p in existing[:5])
                    + (", ..." if len(existing) > 5 else ""))
        return
    shown = ", ".join(str(p) for p in existing[:5]) + (
        f" and {len(existing) - 5} more" if len(existing) > 5 else "")
    raise ConfigError(f"would overwrite {shown}: nothing was done; pass --overwrite to "
                      "replace them, or choose another --save / --out folder")


def _seen_in_training(args: argparse.Namespace, bags: list[Path]
                      ) -> tuple[dict[str, Any] | None, dict[str, str]]:
    """The model's training record (file, window rule, grouping) and, per bag it trained or
    validated on (same fingerprint), that side; warns naming each such bag.

    Raises:
        ModelError: with ``--strict`` when there is such a bag, or an unreadable record.
    """
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.errors import ModelError
    from contact_viewer.model.train import TRAINING_FILE, read_training_record, trained_on

    record = read_training_record(args.model)
    if record is None:
        return None, {}
    path = Path(args.model) / TRAINING_FILE
    summary = {"file": str(path), "window_rule": record.get("window_rule"),
               "group": record.get("group"),
               "bags": len([b for b in record.get("bags", []) if isinstance(b, dict)])}
    seen: dict[str, str] = {}
    for bag in bags:
        try:
            fp = fingerprint(bag)
        except OSError:
            continue  # reported when the bag is evaluated
        entry = trained_on(record, fp.size, fp.sha)
        if entry is not None:
            seen[str(bag)] = str(entry["split"])
            common.warn(f"{bag}: the model was trained on this bag ({entry['split']} bag "
                        f"{entry.get('bag_id', '?')} in {path}, same fingerprint): its figures "
                        "are no test of the model")
    if seen and args.strict:
        raise ModelError(f"--strict: not evaluating on {len(seen)} bag(s) the model was "
                         f"trained on: {', '.join(seen)}", path=path)
    return summary, seen


def _summary_id(report: Any) -> str:
    import uuid

    trials = ",".join(sorted(str(r.bag) for r in report.results))
    return str(uuid.uuid5(uuid.NAMESPACE_URL,
                          f"contact-viewer:evaluation:{report.model['model_id']}:{trials}"))


def _view_trial(bag: Path, model: Any, settings: Any, cache: Any, sinks: Any,
                args: argparse.Namespace) -> BagPredictions:
    """One trial's recording: the normal view of the bag plus the model's predictions."""
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.session.label_file import StoredLabels, read_bag_labels
    from contact_viewer.viewer import paths
    from contact_viewer.viewer.bag_view import ViewSettings, log_bag
    from contact_viewer.viewer.predictions import ModelHook

    check_path(bag)
    fp = fingerprint(bag)
    label_file, doc = read_bag_labels(bag, fp, args.labels_dir)  # a bad file is an error here
    # log_bag checks the file against this reading (recomputed when made from another one).
    vs = ViewSettings(read=settings.read, analysis=settings.analysis,
                      raw_images=args.raw_images,
                      labels=StoredLabels(label_file, doc) if doc else None)
    view.resolve_blueprint(args.blueprint, [], model=True)
    rec = sinks.open(bag, fp.recording_id, None)

    def send_layout(roles: Any) -> None:
        cameras = [paths.camera(t) for t in roles.cameras]
        blueprint = view.resolve_blueprint(args.blueprint, cameras, model=True)
        if blueprint is None:
            rec.log_file_from_path(Path(args.blueprint))
        else:
            rec.send_blueprint(blueprint, make_active=True, make_default=True)

    try:
        shown = log_bag(bag, rec, vs, on_roles=send_layout,
                        model=ModelHook(model=model, cache=cache, stride_s=settings.stride_s,
                                        window_rule=settings.window_rule))
    finally:
        rec.flush()
    assert shown.predictions is not None
    result = shown.predictions
    if doc is not None:
        result.label_file = label_file
        result.labels = shown.labels
    result.warnings = [*shown.data.warnings, *shown.analysis.warnings,
                       *(shown.labels.warnings if shown.labels else ())]
    return result

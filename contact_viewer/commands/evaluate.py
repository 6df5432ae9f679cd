"""``evaluate``: metrics of a trained model on labelled bags, and the viewer.

Every window of every bag is predicted (see ``contact_viewer.model.bagpass`` for windows,
truth and the cache) and compared with its truth: per-class precision / recall / F1, macro
F1, binary contact F1 (the paper's Tables I and II), confusion matrices and a per-trial
table (``model.report.EvaluationReport``). ``out`` writes them as files (see
``contact_viewer.model.report``). With a viewer, each bag opens as its own recording (the
normal view plus the model's lanes) with a summary recording beside them; ``save`` writes
those as ``DIR/<bag>.rrd`` and ``DIR/evaluation.rrd``; without a display (and no ``save``)
they go in ``out`` (or the current folder), replacing earlier ones.

Nothing the user named is overwritten silently: when a recording of ``save`` or a report file
already exists, :func:`evaluate` stops before any work, naming the files, unless
``overwrite``. A bag none
of whose windows is labelled (its intervals miss the decoded audio, carry no class of the
model, or come from a label file made from another reading) is an error naming the cause,
not a trial scored 0: it is left out of the metrics. Model directory problems (missing,
incomplete, other classes, another window length than ``window_s``) are raised before any
bag is read. A bag whose fingerprint the model's ``training.json`` lists as a training or
validation bag is named in a warning and marked in the report; ``strict`` refuses it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from contact_viewer.commands.common import discover
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.view import ViewerOutput
from contact_viewer.errors import (
    BagError,
    ConfigError,
    ContactViewerError,
    ModelError,
    ParameterError,
)
from contact_viewer.fsio import check_writable
from contact_viewer.model.device import EncoderRuntime
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES, WindowRule

if TYPE_CHECKING:
    from contact_viewer.commands.executor import ExecutorSettings
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.model.base import Model
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.report import EvaluationReport
    from contact_viewer.session.settings import SessionSettings
    from contact_viewer.viewer.sinks import Sinks

#: The name of the summary recording (``evaluation.rrd``).
SUMMARY_NAME = "evaluation"


@dataclass(frozen=True)
class EvaluateSettings:
    """What ``evaluate`` needs besides the bags.

    Attributes:
        model: the model directory.
        session: reading, segmentation, noise references, label files.
        out: folder for predictions.csv, report.json, report.md, confusion*.png; None =
            no files.
        window_s: the window length the model must have, seconds; None = the model's.
        stride_s: hop between windows, seconds; None = the model's.
        cache: read and write the prediction cache.
        overwrite: replace existing recordings and report files.
        strict: refuse (ModelError) bags the model was trained or validated on.
        window_rule: which windows get a truth, ``majority`` or ``inside``.
        encoders: fusion encoder checkpoints replacing the model's, name -> path.
        viewer: open one recording per bag and a summary (False: metrics and files only;
            frames are not read).
        output: where the recordings go (a folder for ``save``).
        runtime: device, batch size and precision of the fusion encoders.
        executor: where the per-bag pass runs without a viewer (``--executor``,
            ``--workers``, ``--scheduler``; each worker loads the model once); None: in this
            process. The report is the same wherever it runs.
    """

    model: Path
    session: BagSettings = field(default_factory=BagSettings)
    out: Path | None = None
    window_s: float | None = None
    stride_s: float | None = None
    cache: bool = True
    overwrite: bool = False
    strict: bool = False
    window_rule: WindowRule = DEFAULT_WINDOW_RULE
    encoders: Mapping[str, Path] = field(default_factory=lambda: MappingProxyType({}))
    viewer: bool = True
    output: ViewerOutput = field(default_factory=ViewerOutput)
    executor: ExecutorSettings | None = None
    runtime: EncoderRuntime = field(default_factory=EncoderRuntime)

    def __post_init__(self) -> None:
        object.__setattr__(self, "encoders", MappingProxyType(
            {n: Path(p).expanduser().resolve() for n, p in self.encoders.items()}))
        out = self.output
        if not self.viewer and (out.save is not None or out.serve or out.connect):
            raise ConfigError("--no-viewer opens no recording; leave out "
                              "--save/--serve/--connect")
        ex = self.executor
        if self.viewer and ex is not None and (ex.kind != "local" or ex.n_workers > 1):
            raise ConfigError(f"--executor {ex.kind} / --workers {ex.workers}: the viewer's "
                              "recordings are made in this process; add --no-viewer to run "
                              "the per-bag pass on workers")
        if out.save is not None and Path(out.save).suffix == ".rrd":
            raise ConfigError(f"--save {out.save}: evaluate writes several recordings (one "
                              "per bag and a summary); give a folder")
        if self.stride_s is not None and not self.stride_s > 0:
            raise ParameterError(f"--stride {self.stride_s} must be > 0 seconds")
        if self.window_s is not None and not (math.isfinite(self.window_s)
                                              and self.window_s > 0):
            raise ParameterError(f"--window {self.window_s} must be > 0 seconds")
        if self.window_rule not in WINDOW_RULES:
            raise ParameterError(f"window rule {self.window_rule!r} is unknown; known: "
                                 f"{', '.join(WINDOW_RULES)}")


@dataclass
class EvaluationRun:
    """What ``evaluate`` made.

    Attributes:
        report: the pooled report (None when no bag could be scored).
        written: the report files written under ``out``.
        recordings: the .rrd files written.
        failures: the bags that could not be scored (unreadable, or no labelled window).
        serving: where the web viewer was served, or None.
    """

    report: EvaluationReport | None = None
    written: list[Path] = field(default_factory=list)
    recordings: list[Path] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    serving: str | None = None

    @property
    def exit_status(self) -> int:
        status = worst_status(self.failures)
        return status if self.report is not None else status or 1


def load_model_checked(settings: EvaluateSettings) -> Model:
    """The model, checked against the four classes and ``window_s`` (ModelError)."""
    from contact_viewer.model import load_model
    from contact_viewer.segments.classes import CLASSES

    return load_model(settings.model, classes=CLASSES, window_s=settings.window_s,
                      encoders=dict(settings.encoders) or None, runtime=settings.runtime)


def evaluate(bags: Sequence[Path], settings: EvaluateSettings,
             progress: Progress | None = None) -> EvaluationRun:
    """Predict and score every window of ``bags`` (folders: every bag found in them).

    The report text and the files written are reported to ``progress`` (as notes) before
    a served viewer blocks; with ``serve`` this returns when serving stops (Ctrl-C).

    Raises:
        ModelError: the model directory is unusable, or ``strict`` and a bag it was
            trained on (both before any bag is read).
        ConfigError: recordings or report files exist and not ``overwrite``.
        OutputError: ``out`` or ``--save`` cannot be written (before any work).
        BagError: no bag at all.
        ViewerError: the viewer or server cannot start.
    """
    from contact_viewer.model import ModelCache
    from contact_viewer.model.device import unused_runtime
    from contact_viewer.model.report import build_report, describe_model, report_text
    from contact_viewer.model.report_files import write_report

    progress = progress or Progress()
    for folder in (settings.out, settings.output.save):  # before any work
        if folder is not None:
            check_writable(folder, folder=True)
    model = load_model_checked(settings)  # every model-directory problem before any work
    if unused := unused_runtime(model.config.kind, settings.runtime):
        progress.warn(f"{settings.model}: {unused}")
    found, failures = discover(bags, progress)
    if not found:
        raise BagError("no bags to work on")
    training, seen = seen_in_training(settings.model, found, progress, strict=settings.strict)
    cache = ModelCache() if settings.cache else None
    sinks = None
    run = EvaluationRun(failures=list(failures))
    if settings.viewer:
        from contact_viewer.commands.view import open_sinks
        from contact_viewer.viewer.layout import resolve_blueprint

        resolve_blueprint(settings.output.blueprint, [], model=True)  # before any work
        sinks = open_sinks(settings.output, len(found) + 1, progress,
                           headless_dir=settings.out)
    try:
        refuse_overwrite(settings, found, sinks, progress)
        progress.begin(len(found), "evaluating")
        scored: dict[int, BagPredictions] = {}
        failed_at: dict[int, Failure] = {}

        def take(k: int, outcome: BagPredictions | Failure) -> None:
            """A bag's outcome, as it finishes (in this process)."""
            bag = found[k]
            if isinstance(outcome, Failure):
                failed_at[k] = outcome
                progress.error(outcome.message)
                progress.advance(str(bag), "error")
                return
            for w in outcome.warnings:
                progress.warn(w if str(bag) in w else f"{bag}: {w}")
            if not any(t is not None for t in outcome.truth):
                failed_at[k] = progress.fail(bag, _no_labelled_window(outcome, model))
                return
            scored[k] = outcome
            progress.advance(str(bag))

        from contact_viewer.model.encoders import observe_batches

        with observe_batches(progress.windows):  # the windows of a bag run in this process
            if sinks is None:
                _bag_pass(found, settings, model, cache, progress, take)
            else:
                for k, bag in enumerate(found):
                    progress.start(bag.name)
                    try:
                        take(k, _view_trial(bag, model, cache, sinks, settings))
                    except ContactViewerError as err:
                        take(k, Failure.of(bag, err))
        progress.close()
        run.failures += [failed_at[k] for k in sorted(failed_at)]  # in the bags' order
        results = [scored[k] for k in sorted(scored)]
        if not results:
            return run
        failed = [{"bag": str(f.path), "error": f.message}
                  for f in run.failures[len(failures):]]  # the bags, not empty folders
        report = build_report(results, describe_model(model, stride_s=settings.stride_s),
                              failed=failed, training=training, seen_in_training=seen)
        run.report = report
        progress.note(report_text(report))
        if settings.out is not None:
            for path in write_report(settings.out, report):
                run.written.append(path)
                progress.note(f"wrote {path}")
        if sinks is not None:
            from contact_viewer.commands.view import finish_outputs
            from contact_viewer.viewer.predictions import log_summary, summary_blueprint

            rec = sinks.open(Path(SUMMARY_NAME), _summary_id(report), summary_blueprint(report))
            log_summary(rec, report)
            rec.flush()
            run.serving = finish_outputs(sinks, progress)
            run.recordings = list(sinks.saved)
        return run
    finally:
        if sinks is not None:
            sinks.close()  # Ctrl-C / SIGTERM mid-run: stop a server we started


@dataclass(frozen=True)
class _BagJob:
    """One bag's pass without a viewer, as sent to a worker (picklable): the model is
    loaded from its directory there, once per worker process."""

    bag: Path
    session: SessionSettings
    model: Path
    model_id: str
    window_s: float | None
    encoders: tuple[tuple[str, Path], ...]
    cache_dir: Path | None
    stride_s: float | None
    window_rule: WindowRule
    runtime: EncoderRuntime = field(default_factory=EncoderRuntime)


#: The model last loaded in this process (a worker keeps it between bags and between runs),
#: by its id (a digest of its config and weights, so a model retrained into the same folder
#: is loaded again), directory, window_s, encoders and runtime.
_MODELS: dict[tuple[str, Path, float | None, tuple[tuple[str, Path], ...], EncoderRuntime],
              Model] = {}


def _bag_pass(bags: Sequence[Path], settings: EvaluateSettings, model: Model,
              cache: ModelCache | None, progress: Progress,
              take: Callable[[int, BagPredictions | Failure], None]) -> None:
    """Predict every bag (no viewer) where ``settings.executor`` says; ``take(index,
    predictions or Failure)`` as each finishes."""
    from contact_viewer.commands.executor import map_bags

    encoders = tuple(sorted(settings.encoders.items()))
    _MODELS.clear()
    _MODELS[(model.model_id, settings.model, settings.window_s, encoders,
             settings.runtime)] = model  # loaded here already
    jobs = [_BagJob(bag, settings.session.session_for(bag), settings.model, model.model_id,
                    settings.window_s, encoders, None if cache is None else cache.directory,
                    settings.stride_s, settings.window_rule, settings.runtime) for bag in bags]
    if settings.executor is None or (settings.executor.kind == "local"
                                     and settings.executor.n_workers <= 1):
        for k, job in enumerate(jobs):
            progress.start(job.bag.name)
            take(k, _predict_job(job))
        return
    map_bags(_predict_job, jobs, settings.executor, on_result=take)


def _predict_job(job: _BagJob) -> BagPredictions | Failure:
    """One bag's predictions (the worker's entry point), or its Failure."""
    from contact_viewer.model import ModelCache
    from contact_viewer.model.bagpass import predict_session
    from contact_viewer.session.bag_session import BagSession

    try:
        key = (job.model_id, job.model, job.window_s, job.encoders, job.runtime)
        model = _MODELS.get(key)
        if model is None:
            model = load_model_checked(EvaluateSettings(
                model=job.model, window_s=job.window_s, encoders=dict(job.encoders),
                runtime=job.runtime))
            _MODELS.clear()  # one model kept, not one per run
            _MODELS[key] = model
        cache = None if job.cache_dir is None else ModelCache(job.cache_dir)
        return predict_session(BagSession.open(job.bag, job.session), model, cache=cache,
                               stride_s=job.stride_s, window_rule=job.window_rule)
    except ContactViewerError as err:
        return Failure.of(job.bag, err)


def _no_labelled_window(result: BagPredictions, model: Model) -> ContactViewerError:
    """The error for a bag none of whose windows is labelled, naming why (a LabelFileError
    when its truth came from a label file, else a ConfigError)."""
    from contact_viewer.errors import LabelFileError
    from contact_viewer.session.label_file import unlabelled_cause

    label_file = result.labels.path if result.labels is not None else result.label_file
    cause = unlabelled_cause(result.segments, result.reading, window_s=model.config.window_s,
                             classes=result.classes, labels=result.labels,
                             label_file=label_file)
    kind = LabelFileError if label_file is not None else ConfigError
    return kind(f"{cause}; nothing of it was scored", path=result.bag)


def refuse_overwrite(settings: EvaluateSettings, bags: Sequence[Path], sinks: Sinks | None,
                     progress: Progress) -> None:
    """Refuse, before any work, to replace existing recordings or report files unless
    ``overwrite`` (ConfigError naming them). Only what the user named is protected: the
    recordings of ``--save DIR`` and the report files in ``--out``; the recordings saved
    instead of a viewer without a display (in ``--out``, or the current folder) replace
    earlier ones."""
    from contact_viewer.model.report import REPORT_FILES

    existing: list[Path] = []
    if sinks is not None and settings.output.save is not None:
        from contact_viewer.viewer.sinks import rrd_path_for

        # The names Sinks.open gives (a second bag of the same name would get a tag).
        targets = [rrd_path_for(b, sinks.output, sinks.n_bags)
                   for b in [*bags, Path(SUMMARY_NAME)]]
        existing += [t for t in dict.fromkeys(targets) if t.exists()]
    if settings.out is not None:
        out = Path(settings.out)
        existing += [out / name for name in REPORT_FILES if (out / name).exists()]
    if not existing:
        return
    if settings.overwrite:
        progress.warn(f"replacing {len(existing)} existing file(s) (--overwrite): "
                      + ", ".join(str(p) for p in existing[:5])
                      + (", ..." if len(existing) > 5 else ""))
        return
    shown = ", ".join(str(p) for p in existing[:5]) + (
        f" and {len(existing) - 5} more" if len(existing) > 5 else "")
    raise ConfigError(f"would overwrite {shown}: nothing was done; pass --overwrite to "
                      "replace them, or choose another --save / --out folder")


def seen_in_training(model_dir: Path, bags: Sequence[Path], progress: Progress, *,
                     strict: bool = False) -> tuple[dict[str, Any] | None, dict[str, str]]:
    """The model's training record (file, window rule, grouping) and, per bag it trained or
    validated on (same fingerprint), that side; warns naming each such bag.

    Raises:
        ModelError: with ``strict`` when there is such a bag, or an unreadable record.
    """
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.model.record import TRAINING_FILE, read_training_record, trained_on

    record = read_training_record(model_dir)
    if record is None:
        return None, {}
    path = Path(model_dir) / TRAINING_FILE
    summary = {"file": str(path), "window_rule": record.get("window_rule"),
               "group": record.get("group"),
               "bags": len([b for b in record.get("bags", []) if isinstance(b, dict)]),
               "class_windows": record.get("class_windows"),
               "class_warnings": [str(w) for w in record.get("class_warnings", [])]}
    seen: dict[str, str] = {}
    for bag in bags:
        try:
            fp = fingerprint(bag)
        except (OSError, BagError):
            continue  # reported when the bag is evaluated
        entry = trained_on(record, fp.size, fp.sha)
        if entry is not None:
            seen[str(bag)] = str(entry["split"])
            progress.warn(f"{bag}: the model was trained on this bag ({entry['split']} bag "
                          f"{entry.get('bag_id', '?')} in {path}, same fingerprint): its "
                          "figures are no test of the model")
    if seen and strict:
        raise ModelError(f"--strict: not evaluating on {len(seen)} bag(s) the model was "
                         f"trained on: {', '.join(seen)}", path=path)
    return summary, seen


def _summary_id(report: EvaluationReport) -> str:
    import uuid

    trials = ",".join(sorted(str(r.bag) for r in report.results))
    return str(uuid.uuid5(uuid.NAMESPACE_URL,
                          f"contact-viewer:evaluation:{report.model['model_id']}:{trials}"))


def _view_trial(bag: Path, model: Model, cache: ModelCache | None, sinks: Sinks,
                settings: EvaluateSettings) -> BagPredictions:
    """One trial's recording: the normal view of the bag plus the model's predictions."""
    from contact_viewer.commands.view import show_bag
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.viewer.predictions import ModelHook

    hook = ModelHook(model=model, cache=cache, stride_s=settings.stride_s,
                     window_rule=settings.window_rule)
    # A label file that cannot be used is an error here (policy "use").
    view = show_bag(bag, sinks, settings.output, settings.session, hook=hook,
                    label_policy="use")
    result = view.session.predictions
    assert isinstance(result, BagPredictions)
    result.warnings = view.session.warnings
    return result

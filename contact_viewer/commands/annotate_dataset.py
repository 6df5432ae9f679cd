"""``annotate DIR``: the dataset page, a table of every bag, and one bag's editing page at a time.

:func:`open_dataset` finds the bags, reads the table (``annotate.dataset``: label files and
the summary cache, no bag decoded) and serves it on the annotate page server (the same
127.0.0.1 server and token as ``annotate BAG``). Opening a bag (:meth:`DatasetRun.open_bag`)
switches the server's tune session to it: the previous bag's recording is closed and its
edit lock released, the new bag's lock taken (held elsewhere: read-only) and the bag read
into a new recording in the background, as ``annotate BAG`` does. Marking a bag reviewed
writes a ``review`` record into its label file. Thresholds changed on the open bag are
carried to the bags of its embodiment (or the selected ones) through ``labels apply-params``'
library (``commands.params``: a preview first, then the write; manual intervals kept).

The JSON API (under ``/TOKEN/dataset/api/``, see :meth:`DatasetRun.get` and
:meth:`DatasetRun.post`): ``table``, ``errors``, ``job`` (GET); ``open``, ``review``,
``preview``, ``apply`` (POST). Times are seconds from a bag's first message.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from contact_viewer.annotate.dataset import DatasetTable, mark_reviewed
from contact_viewer.annotate.evaluation import (
    Evaluation,
    read_evaluation,
    read_trial,
    trial_predictions,
)
from contact_viewer.commands.annotate import (
    AnnotateRun,
    AnnotateSettings,
    attach_bag,
    open_server,
)
from contact_viewer.commands.common import discover
from contact_viewer.commands.progress import Progress
from contact_viewer.errors import BagError, ContactViewerError
from contact_viewer.session.label_file import current_user
from contact_viewer.session.summary_cache import SummaryCache, cache_path

if TYPE_CHECKING:
    from contact_viewer.annotate.server import AnnotateServer
    from contact_viewer.commands.params import ParamsPreview


class RequestError(ContactViewerError):
    """A dataset page's request that is malformed or cannot be done now (the message says
    why; the page shows it)."""


@dataclass
class Job:
    """A background job of the page (a preview or a write), polled by ``GET job``.

    Attributes:
        kind: ``preview`` or ``apply``.
        progress: its bags done / total.
        summary: the result's summary line (``commands.params.ParamsPreview.summary``).
        changes: one line per bag.
        error: the message when it failed.
        finished: it ended (done or failed).
    """

    kind: str
    progress: Progress = field(default_factory=Progress)
    summary: str = ""
    changes: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None
    finished: bool = False
    result: ParamsPreview | None = None

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "done": self.progress.done, "total": self.progress.total,
                "summary": self.summary, "changes": self.changes, "error": self.error,
                "finished": self.finished}


@dataclass
class DatasetRun:
    """The dataset page being served (a context manager: leaving it closes everything).

    Attributes:
        bags: the bags, in the order found.
        settings: as ``annotate BAG``'s.
        server: the page server (serving).
        table: the table's rows.
        evaluation: the evaluation folder's errors, or None.
        current: the open bag's run, or None.
        index: the open bag's row, or None.
    """

    bags: list[Path]
    settings: AnnotateSettings
    server: AnnotateServer
    table: DatasetTable
    evaluation: Evaluation | None = None
    current: AnnotateRun | None = None
    index: int | None = None
    job: Job | None = None
    _lock: threading.RLock = field(default_factory=threading.RLock)
    _loading: Future[None] | None = None
    #: One long-lived thread makes, fills and closes every bag's recording (as the main
    #: thread does for ``annotate BAG``); requests wait on it.
    _worker: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(
        max_workers=1, thread_name_prefix="annotate-bag"))
    _preview: ParamsPreview | None = None

    @property
    def url(self) -> str:
        """The dataset page's address (with its token)."""
        return self.server.url

    @property
    def user(self) -> str:
        return self.settings.user or current_user()

    # -- bags -----------------------------------------------------------------------------

    def open_bag(self, index: int) -> AnnotateRun:
        """Make bag ``index`` the server's editing page (the previous one closed, its lock
        released); it is read in the background (the page shows "reading ..." until then).

        Raises:
            RequestError: no such row.
            BagError, LabelFileError, ViewerError: as ``annotate BAG``.
        """
        with self._lock:
            if not 0 <= index < len(self.bags):
                raise RequestError(f"no bag {index}: the dataset has {len(self.bags)}")
            self.close_bag()
            run = self._worker.submit(attach_bag, self.bags[index], self.settings,
                                      self.server).result()
            run.model = self.evaluation is not None \
                and self.bags[index].name in self.evaluation.windows
            if run.model:
                run.on_logged = self._log_trial
            self.current, self.index = run, index
            self._loading = self._worker.submit(self._load, run, index)
            return run

    def _load(self, run: AnnotateRun, index: int) -> None:
        # Not under self._lock: close_bag holds it while it waits for this thread.
        try:
            run.load(Progress())
        except ContactViewerError:
            pass  # the page shows it (AnnotatePage.failed)
        except Exception as err:  # a bug: on the page, not lost in a worker thread
            run.page.failed(f"internal error: {type(err).__name__}: {err}")
        if self.current is run:
            self.table.refresh(index)  # a new label file, or the reading rechecked

    def _log_trial(self, run: AnnotateRun) -> None:
        """The evaluation's windows of the open bag as the viewer's prediction, probability
        and error lanes (``viewer.predictions.log_predictions``; read from predictions.csv,
        no model runs)."""
        from contact_viewer.viewer.predictions import log_predictions

        assert self.evaluation is not None and run.view is not None
        trial = read_trial(self.evaluation.folder, run.bag.name)
        if trial is None:
            return
        result = trial_predictions(trial, run.view.session)
        log_predictions(run.rec, result)
        run.view.predictions = result
        run.view.session.predictions = result  # the page's strip draws them too

    def close_bag(self) -> None:
        """Close the open bag (its recording, its lock); its row is read again."""
        with self._lock:
            loading, self._loading = self._loading, None
            if loading is not None:
                loading.result()
            if self.current is not None:
                current = self.current
                self._worker.submit(lambda: current.close(keep_server=True)).result()
                if self.index is not None:
                    self.table.refresh(self.index)
            self.current, self.index = None, None

    def review(self, index: int, reviewed: bool = True) -> dict[str, Any]:
        """Mark bag ``index`` reviewed by this page's user now (or clear it), in its label
        file; an open bag is closed first (its session would save over the mark)."""
        with self._lock:
            if not 0 <= index < len(self.bags):
                raise RequestError(f"no bag {index}: the dataset has {len(self.bags)}")
            if self.index == index:
                self.close_bag()
            mark_reviewed(self.table.rows[index], self.user, reviewed=reviewed)
            return self.table.refresh(index).to_json(index)

    # -- thresholds to other bags -----------------------------------------------------------

    def start_preview(self, indices: Sequence[int] | None) -> Job:
        """Preview the open bag's parameters on the bags of its embodiment (``indices``
        None) or on the rows ``indices``, in the background."""
        with self._lock:
            if self.current is None or self.index is None:
                raise RequestError("open the bag whose thresholds you changed first")
            if self.job is not None and not self.job.finished:
                raise RequestError(f"a {self.job.kind} is running; wait for it")
            params = _params_module()
            source = self.bags[self.index]
            if indices is None:
                targets, embodiment = list(self.bags), None
            else:
                bad = [i for i in indices if not 0 <= i < len(self.bags)]
                if bad:
                    raise RequestError(f"no bag {bad[0]}: the dataset has {len(self.bags)}")
                targets, embodiment = [self.bags[i] for i in indices], "any"
            apply_settings = params.ApplySettings(session=self.settings.bags,
                                                  embodiment=embodiment, user=self.user)
            job = Job("preview")
            self.job = job

            def work() -> ParamsPreview:
                preview: ParamsPreview = params.preview_params(source, targets, apply_settings,
                                                progress=job.progress)
                self._preview = preview
                return preview

            self._run_job(job, work)
            return job

    def start_apply(self) -> Job:
        """Write what the last preview computed, in the background."""
        with self._lock:
            if self._preview is None:
                raise RequestError("preview first: nothing to apply")
            if self.job is not None and not self.job.finished:
                raise RequestError(f"a {self.job.kind} is running; wait for it")
            params = _params_module()
            preview, self._preview = self._preview, None
            job = Job("apply")
            self.job = job

            def work() -> ParamsPreview:
                done: ParamsPreview = params.apply_params(preview, progress=job.progress)
                with self._lock:
                    index = {b.resolve(): i for i, b in enumerate(self.bags)}
                    for change in done.changes:
                        i = index.get(Path(change.bag).resolve())
                        if i is not None:
                            self.table.refresh(i)
                return done

            self._run_job(job, work)
            return job

    def _run_job(self, job: Job, work: Callable[[], ParamsPreview]) -> None:
        def target() -> None:
            try:
                result = work()
                job.result = result
                job.summary = str(result.summary())
                job.changes = [{"bag": Path(c.bag).name, "status": c.status, "line": c.line(),
                                "written": bool(c.written)} for c in result.changes]
            except ContactViewerError as err:
                job.error = str(err)
            except Exception as err:  # a bug must reach the page, not kill the server
                job.error = f"internal error: {type(err).__name__}: {err}"
            finally:
                job.finished = True

        threading.Thread(target=target, daemon=True, name=f"annotate-{job.kind}").start()

    # -- the JSON API -----------------------------------------------------------------------

    def get(self, parts: Sequence[str], query: Mapping[str, str]) -> tuple[int, Any]:
        """``GET /dataset/api/NAME``: (HTTP status, JSON)."""
        with self._lock:
            if list(parts) == ["table"]:
                if self.index is not None:  # its session saves every change at once
                    self.table.refresh(self.index)
                return 200, self.table.payload(self.index)
            if list(parts) == ["errors"]:
                return 200, self._errors()
            if list(parts) == ["job"]:
                return 200, None if self.job is None else self.job.to_json()
        return 404, {"ok": False, "message": "not found"}

    def post(self, parts: Sequence[str], body: Mapping[str, Any]) -> tuple[int, Any]:
        """``POST /dataset/api/NAME`` with a JSON object: (HTTP status, JSON)."""
        name = "/".join(parts)
        try:
            if name == "open":
                run = self.open_bag(_int(body, "index"))
                return 200, {"ok": True, "index": self.index, "bag": run.bag.name,
                             "message": f"opening {run.bag.name}"}
            if name == "close":
                self.close_bag()
                return 200, {"ok": True, "message": "closed"}
            if name == "review":
                row = self.review(_int(body, "index"), bool(body.get("reviewed", True)))
                return 200, {"ok": True, "row": row, "message": f"{row['name']}: " + (
                    f"reviewed by {row['reviewed_by']}" if row["reviewed_by"] else "not reviewed")}
            if name == "preview":
                rows = body.get("indices")
                indices = None if rows is None else [_int({"i": i}, "i") for i in rows]
                return 200, {"ok": True, "job": self.start_preview(indices).to_json()}
            if name == "apply":
                return 200, {"ok": True, "job": self.start_apply().to_json()}
        except RequestError as err:
            return 400, {"ok": False, "message": str(err)}
        except ContactViewerError as err:
            return 409, {"ok": False, "message": f"error: {err}"}
        return 404, {"ok": False, "message": f"no action {name!r}"}

    def _errors(self) -> dict[str, Any]:
        if self.evaluation is None:
            return {"errors": [], "kinds": [], "model": "", "folder": None}
        index = {b.name: i for i, b in enumerate(self.bags)}
        errors = [{**e.to_json(), "index": index.get(e.bag)} for e in self.evaluation.errors]
        return {"errors": errors, "kinds": sorted({e["kind"] for e in errors}),
                "model": self.evaluation.model, "folder": str(self.evaluation.folder)}

    # -- closing ----------------------------------------------------------------------------

    def close(self) -> None:
        """Close the open bag and stop the page server."""
        self.close_bag()
        self._worker.shutdown()
        self.server.close()

    def __enter__(self) -> DatasetRun:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _int(body: Mapping[str, Any], key: str) -> int:
    value = body.get(key)
    if isinstance(value, bool) or not isinstance(value, int):
        raise RequestError(f"{key!r} must be an integer, not {value!r}")
    return value


def _params_module() -> Any:
    """``commands.params`` (``labels apply-params``' library)."""
    try:
        return importlib.import_module("contact_viewer.commands.params")
    except ImportError as err:
        raise RequestError("applying thresholds to other bags needs contact_viewer."
                           f"commands.params, which this install lacks ({err})") from err


#: Where ``annotate DIR --model MODEL`` writes its evaluation, beside the summary cache.
EVALUATIONS_DIR = ".evaluations"


def evaluation_folder(labels_dir: Path | None, model: Path) -> Path:
    """The folder ``annotate DIR --model MODEL`` evaluates into: one per model directory,
    beside the summary cache of ``labels_dir`` (``session.summary_cache.cache_path``)."""
    import hashlib

    model = Path(model).expanduser().resolve()
    tag = hashlib.blake2b(str(model).encode(), digest_size=4).hexdigest()
    return cache_path(labels_dir).parent / EVALUATIONS_DIR / f"{model.name}-{tag}"


def evaluate_for_page(bags: Sequence[Path], model: Path, settings: AnnotateSettings,
                      progress: Progress) -> Path:
    """``evaluate BAGS --model MODEL --no-viewer --out FOLDER`` (:func:`evaluation_folder`,
    replaced; the prediction cache used): the folder the page then reads as
    ``--evaluation``. A ``features`` model runs without torch.

    Raises:
        ModelError: the model directory is unusable, or no bag has a labelled window.
        OutputError: the folder cannot be written.
    """
    from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
    from contact_viewer.errors import ModelError

    out = evaluation_folder(settings.bags.labels_dir, model)
    done = evaluate(bags, EvaluateSettings(model=Path(model), session=settings.bags, out=out,
                                           viewer=False, overwrite=True), progress)
    if done.report is None:
        raise ModelError(f"{model}: no bag could be scored (none has a labelled window: "
                         "segment the bags or make their label files first)")
    return out


def open_dataset(paths: Sequence[Path], settings: AnnotateSettings | None = None, *,
                 evaluation: Path | None = None, model: Path | None = None,
                 progress: Progress | None = None) -> DatasetRun:
    """Find the bags under ``paths``, read the table and serve the dataset page; with
    ``model``, evaluate it on the bags first (:func:`evaluate_for_page`) and show that
    evaluation as ``evaluation`` would.

    Raises:
        BagError: no bag found.
        ConfigError: the evaluation folder cannot be read, or both it and a model given; the
            web viewer is missing.
        ModelError: the model cannot be used, or scores no bag.
        ViewerError: the page's port cannot be bound.
        OutputError: ``--labels-dir`` (or the evaluation's folder) cannot be written.
    """
    from contact_viewer.errors import ConfigError

    settings = settings or AnnotateSettings()
    progress = progress or Progress()
    if evaluation is not None and model is not None:
        raise ConfigError("give --model (evaluated here) or --evaluation (a folder evaluate "
                          "wrote), not both")
    settings.bags.check_labels_dir()
    found, failures = discover(paths, progress)
    if not found:
        raise BagError("no bag found in " + ", ".join(str(p) for p in paths)
                       + ("" if not failures else f" ({failures[0].message})"))
    if model is not None:
        evaluation = evaluate_for_page(found, model, settings, progress)
    evaluated = read_evaluation(evaluation) if evaluation is not None else None
    labels_dir = settings.bags.labels_dir
    table = DatasetTable(found, labels_dir, SummaryCache(cache_path(labels_dir)),
                         errors=evaluated.errors_by_bag() if evaluated else None,
                         windows=evaluated.windows if evaluated else {})
    server = open_server(settings)
    run = DatasetRun(list(found), settings, server, table, evaluated)
    server.dataset = run
    server.start()
    return run

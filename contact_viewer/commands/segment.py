"""``segment``: automatic intervals into label files, for many bags, in worker processes.

:func:`segment_bags` segments each bag and brings its label file up to date (see
``contact_viewer.commands.segment_batch`` for what new / unchanged / updated / kept / error mean);
manual corrections are never overwritten unless ``overwrite``. Force contact from the
force-torque sensor is compared with the audio contact. It returns one ``BagResult`` per
bag; :func:`summary_table` is the table ``contact-viewer segment`` prints.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from contact_viewer import stopping
from contact_viewer.commands.common import discover, named_one_bag
from contact_viewer.commands.executor import ExecutorSettings, map_bags
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.segment_batch import (
    STATUSES,
    BagResult,
    SegmentJob,
    error_result,
    run_job,
)
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError, LabelFileError
from contact_viewer.session.analysis import ForceSettings


@dataclass(frozen=True)
class SegmentSettings:
    """What ``segment`` needs besides the bags.

    Attributes:
        session: reading, segmentation, noise references, label files.
        jobs: bags segmented in parallel by this many worker processes (1: in this
            process; 0: one per CPU).
        overwrite: replace label files that hold manual edits (the old file kept as .bak).
        write: write label files; False reports what would change and writes nothing.
        force: how force contact is found (threshold in N, shortest disagreement in s).
        executor: where the bags are segmented (``--executor local|dask``, ``--scheduler``,
            ``--workers``; see ``commands.executor``); None: ``jobs`` local processes.
    """

    session: BagSettings = field(default_factory=BagSettings)
    jobs: int = 1
    overwrite: bool = False
    write: bool = True
    force: ForceSettings = field(default_factory=ForceSettings)
    executor: ExecutorSettings | None = None

    def __post_init__(self) -> None:
        if self.jobs < 0:
            raise ConfigError(f"--jobs {self.jobs} must be >= 0 (0 = one per CPU)")

    @property
    def workers(self) -> int:
        """Workers used (``executor.workers`` or ``jobs``, 0 resolved to the CPU count)."""
        if self.executor is not None:
            return self.executor.n_workers
        return self.jobs or (os.cpu_count() or 1)


@dataclass
class SegmentRun:
    """What ``segment`` did.

    Attributes:
        results: one result per bag finished, in the order the bags were found (also
            ``status="error"`` ones).
        failures: folders holding no bag.
        n_bags: the bags found.
        single: one bag was named (shown as one object, with its intervals).
        interrupted: Ctrl-C or SIGTERM stopped the run; ``results`` holds the bags finished (every
            label file written is complete: writes are atomic).
    """

    results: list[BagResult] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    n_bags: int = 0
    single: bool = False
    interrupted: bool = False

    @property
    def exit_status(self) -> int:
        if self.interrupted:
            return stopping.exit_status()  # 130 after Ctrl-C, 143 after SIGTERM
        return max(worst_status(self.failures),
                   max((r.exit_code for r in self.results if r.status == "error"), default=0))


def segment_bags(bags: Sequence[Path], settings: SegmentSettings | None = None,
                 progress: Progress | None = None) -> SegmentRun:
    """Segment each bag (folders: every bag found in them) into its label file.

    Two bags sharing one label file (``run.bag`` and ``run.mcap``, or equal names with
    ``labels_dir``) would overwrite each other's labels: only the first may use it, the
    other is an error. Errors of single bags are results (``status="error"``); the
    progress hears of each bag as it finishes.

    Raises:
        ConfigError: settings that no bag can be segmented with (a ``reference`` mode with
            no reference for a bag), before any bag is read.
        OutputError: ``labels_dir`` cannot be written (unless ``write`` is off), before any
            bag is read.
    """
    from contact_viewer.session.label_file import find_label_file

    settings = settings or SegmentSettings()
    progress = progress or Progress()
    if settings.write:
        settings.session.check_labels_dir()
    found, failures = discover(bags, progress)
    run = SegmentRun(failures=failures, n_bags=len(found), single=named_one_bag(bags, found))
    session = settings.session
    jobs: list[SegmentJob] = []
    early: dict[int, BagResult] = {}
    owners: dict[Path, Path] = {}
    for i, bag in enumerate(found):
        target = find_label_file(bag, session.labels_dir)
        key = target.resolve()
        if key in owners:
            early[i] = error_result(bag, LabelFileError(
                f"its label file {target} is also that of {owners[key]} (same name): "
                "rename one bag, or use --labels-dir only with distinct names"))
        else:
            owners[key] = bag
        jobs.append(SegmentJob(bag=bag, settings=session.analysis_for(bag), read=session.read,
                               labels_dir=session.labels_dir, overwrite=settings.overwrite,
                               force=settings.force, write=settings.write))

    results: list[BagResult | None] = [early.get(i) for i in range(len(found))]
    todo = [i for i in range(len(found)) if i not in early]
    progress.begin(len(found), "segment")

    def report(result: BagResult) -> None:
        if result.status == "error":
            progress.error(result.error or f"{result.bag}: failed", details=result.traceback)
        else:
            for w in result.warnings:
                progress.warn(w)
        progress.advance(str(result.bag), result.status)

    for result in early.values():
        report(result)

    def done(k: int, result: BagResult) -> None:
        results[todo[k]] = result
        report(result)

    try:
        run_jobs([jobs[i] for i in todo], settings.workers, done, settings.executor)
    except KeyboardInterrupt:
        run.interrupted = True
    progress.close()
    run.results = [r for r in results if r is not None]
    if settings.write:
        record_summaries(run.results, session.labels_dir)
    return run


def record_summaries(results: Sequence[BagResult], labels_dir: Path | None) -> None:
    """Keep what segmenting found of each bag (warnings, force/audio disagreement, the
    reading and its duration) in the summary cache the dataset page reads
    (``session.summary_cache``), so that page decodes no bag."""
    from contact_viewer.session.summary_cache import SummaryCache, cache_path

    cache = SummaryCache(cache_path(labels_dir))
    for result in results:
        if result.status == "error" or result.document is None:
            continue
        try:
            fp = cache.fingerprint(result.bag)
        except OSError:
            continue
        reading = result.document.get("reading")
        duration = reading.get("duration_s") if isinstance(reading, dict) else None
        cache.put(fp, warnings=list(result.warnings), disagreement_s=result.disagreement_s,
                  reading=reading, duration_s=duration, segmented=True)
    cache.save()


def run_jobs(jobs: Sequence[SegmentJob], n_workers: int,
             on_result: Callable[[int, BagResult], None],
             executor: ExecutorSettings | None = None) -> None:
    """Run ``jobs`` where ``executor`` says (default: ``n_workers`` local processes, in this
    process when 1), through ``commands.executor.map_bags``.

    ``on_result(index, result)`` is called in this process as each bag finishes. On Ctrl-C
    the pending bags are cancelled, the workers stopped (label files are written
    atomically, so each holds its old or its new document, complete) and KeyboardInterrupt
    is raised again.
    """
    map_bags(run_job, jobs, executor or ExecutorSettings(workers=n_workers), on_result,
             on_error=lambda job, err: error_result(job.bag, err))  # a worker died


def _fmt_s(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def summary_table(results: Sequence[BagResult], *, dry_run: bool = False) -> str:
    """The per-bag table and a one-line total, as printed by ``contact-viewer segment``
    (seconds of contact and of force/audio disagreement)."""
    header = ("bag", "intervals", "contact s", "disagree s", "warnings", "status")
    rows = []
    for r in results:
        ok = r.status != "error"
        rows.append((str(r.bag), str(r.n_intervals) if ok else "-",
                     _fmt_s(r.contact_s) if ok else "-", _fmt_s(r.disagreement_s),
                     str(len(r.warnings)) if ok else "-", r.status))
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h)
              for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        first = cells[0].ljust(widths[0])
        rest = [c.rjust(w) for c, w in zip(cells[1:-1], widths[1:-1], strict=True)]
        return "  ".join([first, *rest, cells[-1]]).rstrip()

    counts = {s: sum(r.status == s for r in results) for s in STATUSES}
    total = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    contact = sum(r.contact_s for r in results if r.status != "error")
    dis = [r.disagreement_s for r in results if r.disagreement_s is not None]
    foot = (f"{len(results)} bag{'s' if len(results) != 1 else ''}: {total or 'none'}; "
            f"{contact:.2f} s contact")
    if dis:
        foot += f", {sum(dis):.2f} s force/audio disagreement"
    if dry_run:
        foot += " (--no-write: nothing written)"
    return "\n".join([line(header), *(line(row) for row in rows), foot])


def intervals_text(result: BagResult) -> str:
    """A bag's intervals, one line each (``contact  0.500 - 1.700 s  leaf``), under a line
    naming the bag, its class and where the intervals came from; empty on error."""
    doc = result.document
    if doc is None:
        return ""
    where = " (from the label file)" if doc["intervals_from"] == "label_file" else ""
    lines = [f"{result.bag} ({doc['label']}){where}:"]
    for s in doc["segments"]:
        kind = "contact    " if s["contact"] else "non-contact"
        lines.append(f"  {kind} {s['start_s']:8.3f} - {s['end_s']:8.3f} s  {s['label']}")
    return "\n".join(lines)

"""``contact-viewer segment DIR_OR_BAGS...``: automatic intervals into label files, in batch.

Each bag is segmented and its label file brought up to date (see
``contact_viewer.commands.segment_batch`` for what new / unchanged / updated / kept / error mean);
manual corrections are never overwritten without ``--force``. Force contact from the
force-torque sensor is compared with the audio contact and the seconds where they disagree
are shown. A summary table goes to stdout (with ``--json`` the per-bag documents instead);
progress goes to stderr: a bar on a terminal, one line per bag otherwise.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from contact_viewer.cli import common

if TYPE_CHECKING:
    from contact_viewer.commands.segment_batch import BagResult, SegmentJob

NAMES = ("segment",)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "segment", help="segment bags (or folders of bags) into their label files",
        description="Run the paper's segmentation on each bag's audio and write the bag's "
                    "label file (atomically; the previous version is kept as .bak). Label "
                    "files with manual edits are kept unless --force. Folders are searched "
                    "recursively for .bag, .mcap, .db3 and ROS 2 bag folders. Times are "
                    "seconds from the bag's first message. Exit status: 0, or the highest "
                    "of the failed bags' error codes.")
    p.add_argument("bags", nargs="+", type=Path, metavar="DIR_OR_BAG")
    p.add_argument("--json", action="store_true",
                   help="print JSON: one object for one bag, else a list (failed bags as "
                        "{bag, status: error, error, exit_code})")
    p.add_argument("--jobs", "-j", type=int, default=1, metavar="N",
                   help="bags segmented in parallel by N worker processes (default 1; "
                        "0 = one per CPU)")
    p.add_argument("--force", action="store_true",
                   help="overwrite label files that hold manual edits (old file kept as .bak)")
    p.add_argument("--no-write", action="store_true",
                   help="write no label file; report what would change")
    p.add_argument("--verbose", "-v", action="store_true",
                   help="list every bag's intervals (the default for a single bag)")
    g = p.add_argument_group("force sensor (a second opinion)")
    g.add_argument("--force-threshold", type=float, metavar="N",
                   help="force contact above N newtons (bias-free |F|; default: automatic, "
                        "median + 5 MAD, at least 0.2 N)")
    g.add_argument("--min-disagreement", type=float, metavar="S",
                   help="ignore force/audio disagreements shorter than S seconds "
                        "(default 0.2)")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def segment_document(bag: Path, args: argparse.Namespace, config: Any) -> dict[str, Any]:
    """The ``--json`` object of one bag (see ``commands.segment_batch.segment_one``).

    Raises:
        ContactViewerError: the bag or its label file cannot be used.
    """
    from contact_viewer.errors import ContactViewerError
    from contact_viewer.commands.segment_batch import run_job

    result = run_job(_job(bag, args, config))
    if result.status == "error" or result.document is None:
        failure = ContactViewerError(result.error or f"{bag}: failed")
        failure.exit_code = result.exit_code
        raise failure
    return result.document


def _job(bag: Path, args: argparse.Namespace, config: Any) -> SegmentJob:
    from contact_viewer.commands.segment_batch import SegmentJob
    from contact_viewer.session.analysis import DEFAULT_MIN_DISAGREEMENT_S, ForceSettings

    min_dis = args.min_disagreement if args.min_disagreement is not None else \
        DEFAULT_MIN_DISAGREEMENT_S
    return SegmentJob(
        bag=bag,
        settings=common.analysis_settings(args, config, bag),
        read=common.read_options(args, config),
        labels_dir=args.labels_dir,
        overwrite=args.force,
        force=ForceSettings(threshold_n=args.force_threshold, min_disagreement_s=min_dis),
        write=not args.no_write,
    )


class Progress:
    """Progress on stderr: a redrawn bar on a terminal, one plain line per bag otherwise."""

    def __init__(self, total: int, stream: IO[str] | None = None, *,
                 enabled: bool = True) -> None:
        self.total = total
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and total > 1
        self.tty = self.stream.isatty()
        self._drawn = False

    def note(self, line: str) -> None:
        """Print a line (a warning) without breaking the bar."""
        self.clear()
        print(line, file=self.stream)
        self._draw_last()

    def advance(self, result: BagResult) -> None:
        self.done += 1
        self._last = result
        if not self.enabled:
            return
        if self.tty:
            self._draw_last()
        else:
            print(f"segment [{self.done}/{self.total}] {result.bag}: {result.status}",
                  file=self.stream, flush=True)

    def _draw_last(self) -> None:
        if not (self.enabled and self.tty and self.done):
            return
        width = shutil.get_terminal_size((80, 24)).columns
        bar_w = 30
        filled = bar_w * self.done // max(self.total, 1)
        text = f"[{'#' * filled}{'.' * (bar_w - filled)}] {self.done}/{self.total} " \
               f"{self._last.bag.name}"
        self.stream.write("\r\x1b[K" + text[: max(10, width - 1)])
        self.stream.flush()
        self._drawn = True

    def clear(self) -> None:
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False


def _jobs(n: int) -> int:
    import os

    from contact_viewer.errors import ConfigError

    if n < 0:
        raise ConfigError(f"--jobs {n} must be >= 0 (0 = one per CPU)")
    return n or (os.cpu_count() or 1)


def run_jobs(jobs: Sequence[SegmentJob], n_workers: int,
             on_result: Callable[[int, BagResult], None]) -> None:
    """Run ``jobs``, in ``n_workers`` spawned processes when more than one.

    ``on_result(index, result)`` is called in this process as each bag finishes. On Ctrl-C
    the pending bags are cancelled, the workers terminated (label files are written
    atomically, so each holds its old or its new document, complete) and KeyboardInterrupt
    is raised again.
    """
    from contact_viewer.commands.segment_batch import ignore_sigint, run_job

    if n_workers <= 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            on_result(i, run_job(job))
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    from contact_viewer.commands.segment_batch import error_result

    executor = ProcessPoolExecutor(max_workers=min(n_workers, len(jobs)),
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=ignore_sigint)
    try:
        pending: dict[Future[BagResult], int] = {
            executor.submit(run_job, job): i for i, job in enumerate(jobs)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = pending.pop(fut)
                try:
                    result = fut.result()
                except Exception as err:  # a worker died (killed, out of memory)
                    result = error_result(jobs[i].bag, err)
                on_result(i, result)
    except BaseException:
        _stop(executor)
        raise
    executor.shutdown(wait=True)


def _stop(executor: Any) -> None:
    """Cancel what has not started and terminate the workers now."""
    processes = list(getattr(executor, "_processes", {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


def _fmt_s(x: float | None) -> str:
    return "-" if x is None else f"{x:.2f}"


def summary_table(results: Sequence[BagResult], *, dry_run: bool = False) -> str:
    """The per-bag table and a one-line total, as printed by ``contact-viewer segment``."""
    from contact_viewer.commands.segment_batch import STATUSES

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


def _print_intervals(result: BagResult, out: IO[str]) -> None:
    doc = result.document
    if doc is None:
        return
    where = " (from the label file)" if doc["intervals_from"] == "label_file" else ""
    print(f"{result.bag} ({doc['label']}){where}:", file=out)
    for s in doc["segments"]:
        kind = "contact    " if s["contact"] else "non-contact"
        print(f"  {kind} {s['start_s']:8.3f} - {s['end_s']:8.3f} s  {s['label']}", file=out)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.bag.discover import find_bags, is_ros2_folder
    from contact_viewer.session.label_file import find_label_file

    config = common.load_app_config(args)
    workers = _jobs(args.jobs)
    bags, problems = find_bags(args.bags)
    status = 0
    for problem in problems:
        common.error(str(problem))
        status = max(status, problem.exit_code)
    single = len(args.bags) == 1 and len(bags) == 1 and (
        not args.bags[0].is_dir() or is_ros2_folder(args.bags[0]))

    # Two bags sharing one label file (run.bag and run.mcap, or equal names with
    # --labels-dir) would overwrite each other's labels: only the first may use it.
    jobs: list[SegmentJob] = []
    early: dict[int, BagResult] = {}
    owners: dict[Path, Path] = {}
    for i, bag in enumerate(bags):
        target = find_label_file(bag, args.labels_dir)
        key = target.resolve()
        if key in owners:
            from contact_viewer.errors import LabelFileError
            from contact_viewer.commands.segment_batch import error_result

            early[i] = error_result(bag, LabelFileError(
                f"its label file {target} is also that of {owners[key]} (same name): "
                "rename one bag, or use --labels-dir only with distinct names"))
        else:
            owners[key] = bag
        jobs.append(_job(bag, args, config))

    results: list[BagResult | None] = [early.get(i) for i in range(len(bags))]
    todo = [i for i in range(len(bags)) if i not in early]
    progress = Progress(len(bags))

    def report(result: BagResult) -> None:
        if result.status == "error":
            progress.note(f"contact-viewer: error: {result.error}")
            if args.debug and result.traceback:
                progress.note(result.traceback.rstrip())
        elif not args.json:
            for w in result.warnings:
                progress.note(f"contact-viewer: warning: {w}")
        progress.advance(result)

    for result in early.values():
        report(result)

    def done(k: int, result: BagResult) -> None:
        results[todo[k]] = result
        report(result)

    interrupted = False
    try:
        run_jobs([jobs[i] for i in todo], workers, done)
    except KeyboardInterrupt:
        interrupted = True
    progress.clear()
    finished = [r for r in results if r is not None]
    if args.json:
        docs = [r.document if r.document is not None else
                {"bag": str(r.bag), "status": "error", "error": r.error,
                 "exit_code": r.exit_code} for r in finished]
        if single:
            if finished and finished[0].document is not None:
                print(json.dumps(finished[0].document, indent=2))
        elif docs or not problems:
            print(json.dumps(docs, indent=2))
    else:
        for r in finished:
            if r.status != "error" and (single or args.verbose):
                _print_intervals(r, sys.stdout)
        if finished:
            print(summary_table(finished, dry_run=args.no_write))
    for r in finished:
        if r.status == "error":
            status = max(status, r.exit_code)
    if interrupted:
        common.error(f"interrupted after {len(finished)} of {len(bags)} bags; every label "
                     "file written is complete (atomic writes)")
        return 130
    return status

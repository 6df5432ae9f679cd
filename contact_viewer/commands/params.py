"""``labels apply-params``: one bag's thresholds carried to the other bags of its embodiment.

After the segmentation parameters were fixed on one bag (``tune``, ``annotate``: they are in
its label file), :func:`preview_params` segments every target bag again with them, on the
batch executor (``commands.executor.map_bags``: local processes or Dask) and says what
would change, writing nothing; :func:`apply_params` then writes the label files the preview
computed (only those still as the preview found them). The dataset page and the command
line both go through these two calls.

For each target bag:

* its own class, reading options and noise reference are used (the source gives only the
  parameters and their preset name);
* its manual intervals are kept and win where they overlap
  (``labels.edits.replace_auto_segments``); only automatic intervals change;
* the change is recorded in its history as an ``apply_params`` edit naming the source bag,
  the source label file, when that file was last saved, the preset and the parameters, and
  who applied them when (a bag without a label file gets a new one holding that edit);
* a label file held by an editor (``tune``, ``annotate``: ``session.edit_lock``) is skipped
  with a note naming the holder, never overwritten; so is a file that changed between the
  preview and the write.

Times are seconds from each bag's first message.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from contact_viewer import stopping
from contact_viewer.commands.common import discover
from contact_viewer.commands.executor import ExecutorSettings, map_bags
from contact_viewer.commands.failure import Failure, internal_error_message, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ContactViewerError, LabelFileError
from contact_viewer.labels.schema import LabelFile
from contact_viewer.segments.segment import Segment
from contact_viewer.streams.options import ReadOptions

#: What the preview found for one bag (see :class:`BagChange`).
ChangeStatus = Literal["change", "new", "same", "skipped", "error"]
#: The embodiments a bag can be (from its file name, ``session.analysis``), or ``any``.
EmbodimentChoice = Literal["probe", "robot", "any"]
#: The history entry's name.
APPLY_OP = "apply_params"


@dataclass(frozen=True)
class ParamsSource:
    """Where the parameters come from: the source bag's label file.

    Attributes:
        bag: the source bag.
        label_file: its label file.
        params: its segmentation parameters (``SegmentationParams.to_dict()``).
        preset: the preset name recorded with them (``paper+custom``), or None.
        saved_at: when that label file was last saved (ISO-8601 UTC, its ``updated_at``).
        embodiment: the source bag's embodiment (``probe`` or ``robot``, from its name).
    """

    bag: Path
    label_file: Path
    params: Mapping[str, float | int]
    preset: str | None
    saved_at: str
    embodiment: str


@dataclass(frozen=True)
class ApplySettings:
    """How the targets are chosen, read and analysed.

    Attributes:
        session: reading options, denoising and noise references, labels folder (the
            segmentation parameters in it are ignored: the source's are used).
        embodiment: which bags found are targets: ``probe``, ``robot``, ``any`` (every
            bag named or found), or None for the source bag's embodiment.
        executor: where the bags are segmented (``--executor``, ``--workers``,
            ``--scheduler``); None: in this process.
        user: the name recorded in the history; None: the login name.
    """

    session: BagSettings = field(default_factory=BagSettings)
    embodiment: EmbodimentChoice | None = None
    executor: ExecutorSettings | None = None
    user: str | None = None


@dataclass(frozen=True)
class BagChange:
    """What the source's parameters do (or did) to one target bag.

    Attributes:
        bag: the target bag.
        status: ``change`` (its label file would be rewritten: intervals or parameters
            differ), ``new`` (it has no label file: one would be written), ``same`` (it
            already holds these intervals and parameters: nothing to write), ``skipped``
            (held by an editor, or changed since the preview: ``note`` says which), or
            ``error`` (``note`` is the message).
        label_file: its label file (existing or where a new one goes), None if unknown.
        added: contact intervals the new segmentation has that match no old one.
        removed: old contact intervals that match no new one.
        moved_s: the largest shift of a start or an end among the contact intervals
            that match (one-to-one, by largest overlap), seconds; 0.0 when none moved.
        n_before: contact intervals before (0 without a label file).
        n_after: contact intervals after.
        n_manual: manual intervals, kept as they were.
        note: why it was skipped, or the error message; None otherwise.
        exit_code: the error's exit status (0 unless ``status == "error"``).
        written: the label file was written (by :func:`apply_params`).
        before: the label file as the preview read it (None: there was none, or error).
        after: the document :func:`apply_params` writes (None: nothing to write).
    """

    bag: Path
    status: ChangeStatus
    label_file: Path | None = None
    added: int = 0
    removed: int = 0
    moved_s: float = 0.0
    n_before: int = 0
    n_after: int = 0
    n_manual: int = 0
    note: str | None = None
    exit_code: int = 0
    written: bool = False
    before: LabelFile | None = None
    after: LabelFile | None = None

    @property
    def writes(self) -> bool:
        """Whether applying writes this bag's label file (``change`` or ``new``)."""
        return self.status in ("change", "new") and self.after is not None

    def line(self) -> str:
        """One line for the preview: ``run3.bag: +1 -0 contact intervals (2 -> 3), moved up
        to 0.120 s, 1 manual kept`` (or its status and note)."""
        if self.status in ("skipped", "error"):
            return f"{self.bag}: {self.status}: {self.note}"
        if self.status == "same":
            return f"{self.bag}: unchanged"
        if self.status == "new":
            text = f"{self.bag}: new label file, {self.n_after} contact intervals"
        else:
            text = (f"{self.bag}: +{self.added} -{self.removed} contact intervals "
                    f"({self.n_before} -> {self.n_after}), moved up to {self.moved_s:.3f} s")
        if self.n_manual:
            text += f", {self.n_manual} manual kept"
        return text + (" (written)" if self.written else "")


@dataclass(frozen=True)
class ParamsPreview:
    """The preview (or, after :func:`apply_params`, the run) of one apply-params.

    Attributes:
        source: where the parameters come from.
        changes: one per target bag, in the order found (the source bag is never one).
        failures: paths named that are no bag and hold none.
        excluded: bags found but of another embodiment (not targets).
        applied: the label files were written (this is :func:`apply_params`'s result).
        interrupted: Ctrl-C stopped the preview; ``changes`` holds the bags finished.
    """

    source: ParamsSource
    changes: tuple[BagChange, ...] = ()
    failures: tuple[Failure, ...] = ()
    excluded: tuple[Path, ...] = ()
    applied: bool = False
    interrupted: bool = False

    @property
    def changing(self) -> tuple[BagChange, ...]:
        """The bags whose label file would be (or was) written."""
        return tuple(c for c in self.changes if c.writes)

    @property
    def rewritten(self) -> tuple[BagChange, ...]:
        """The bags whose existing label file would be (or was) rewritten (``change``)."""
        return tuple(c for c in self.changing if c.status == "change")

    @property
    def added(self) -> int:
        """Contact intervals added over the label files rewritten (not the new ones)."""
        return sum(c.added for c in self.rewritten)

    @property
    def removed(self) -> int:
        """Contact intervals removed over the label files rewritten."""
        return sum(c.removed for c in self.rewritten)

    @property
    def moved_s(self) -> float:
        """The largest boundary shift over the label files rewritten, seconds."""
        return max((c.moved_s for c in self.rewritten), default=0.0)

    @property
    def exit_status(self) -> int:
        """0, 130 / 143 when Ctrl-C / SIGTERM interrupted it, else the highest exit status of
        the failed bags."""
        if self.interrupted:
            return stopping.exit_status()
        return max(worst_status(self.failures),
                   max((c.exit_code for c in self.changes if c.status == "error"), default=0))

    def summary(self) -> str:
        """``12 bags change: +3 contact intervals, -1, boundaries moved by up to 0.200 s``
        (over the label files rewritten) and what else happened (new label files, unchanged,
        skipped, failed, other embodiment)."""
        n = len(self.rewritten)
        verb = ("changed" if self.applied else "change") if n != 1 else \
            ("changed" if self.applied else "changes")
        text = (f"{n} bag{'s' if n != 1 else ''} {verb}: +{self.added} contact intervals, "
                f"-{self.removed}, boundaries moved by up to {self.moved_s:.3f} s")
        if self.applied:
            n_written = sum(c.written for c in self.changes)
            text += f"; {n_written} label file{'s' if n_written != 1 else ''} written"
        counts = [(sum(c.status == s for c in self.changes), word) for s, word in
                  (("new", "new label file"), ("same", "unchanged"), ("skipped", "skipped"),
                   ("error", "failed"))]
        more = [f"{k} {word}{'s' if k != 1 and word.endswith('file') else ''}"
                for k, word in counts if k]
        if self.excluded:
            more.append(f"{len(self.excluded)} of another embodiment left out")
        if more:
            text += "; " + ", ".join(more)
        return text + (f" (parameters of {self.source.bag}, {self.source.preset or 'custom'})")

    def text(self) -> str:
        """The per-bag lines, then :meth:`summary`."""
        return "\n".join([*(c.line() for c in self.changes), self.summary()])


# -- the source -------------------------------------------------------------------------------

def read_source(bag: Path, labels_dir: Path | None = None) -> ParamsSource:
    """The parameters in ``bag``'s label file.

    Raises:
        BagError: ``bag`` is missing or no bag.
        LabelFileError: it has no label file (tune it first), or that cannot be read.
    """
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.session.analysis import embodiment_from_filename
    from contact_viewer.session.label_file import read_bag_labels

    bag = Path(bag)
    check_path(bag)
    path, doc = read_bag_labels(bag, fingerprint(bag), labels_dir)
    if doc is None:
        raise LabelFileError(f"{bag}: has no label file ({path}) to take parameters from: "
                             "fix them first (`contact-viewer tune BAG` saves them)")
    return ParamsSource(bag=bag, label_file=path, params=dict(doc.params), preset=doc.preset,
                        saved_at=doc.updated_at, embodiment=embodiment_from_filename(bag))


# -- comparing intervals ----------------------------------------------------------------------

def interval_changes(old: Sequence[Segment], new: Sequence[Segment]
                     ) -> tuple[int, int, float]:
    """(added, removed, moved_s) between two interval lists, contact intervals only.

    Intervals are paired one-to-one, largest overlap first; ``added`` counts new ones left
    unpaired, ``removed`` old ones left unpaired, ``moved_s`` is the largest start or end
    shift of a pair (seconds, 0.0 without pairs).
    """
    a = [s for s in old if s.contact]
    b = [s for s in new if s.contact]
    overlaps = sorted(((min(x.end_s, y.end_s) - max(x.start_s, y.start_s), i, j)
                       for i, x in enumerate(a) for j, y in enumerate(b)), reverse=True)
    used_a: set[int] = set()
    used_b: set[int] = set()
    moved = 0.0
    for overlap, i, j in overlaps:
        if overlap <= 0:
            break
        if i in used_a or j in used_b:
            continue
        used_a.add(i)
        used_b.add(j)
        moved = max(moved, abs(a[i].start_s - b[j].start_s), abs(a[i].end_s - b[j].end_s))
    return len(b) - len(used_b), len(a) - len(used_a), moved


# -- one bag (runs on a worker) ---------------------------------------------------------------

@dataclass(frozen=True)
class _Job:
    bag: Path
    source: ParamsSource
    session: BagSettings
    read: ReadOptions
    user: str
    time: str


def _held_note(holder: str) -> str:
    return f"its label file is being edited by {holder}; close that editor and apply again"


def preview_one(job: _Job) -> BagChange:
    """The change of one bag (the executor's entry point; a failure becomes a result)."""
    try:
        return _preview(job)
    except ContactViewerError as err:
        message = str(err) if err.path is not None else f"{job.bag}: {err}"
        return BagChange(bag=job.bag, status="error", note=message, exit_code=err.exit_code)
    except Exception as err:  # a bug must not take the batch down with it
        return BagChange(bag=job.bag, status="error", exit_code=1,
                         note=internal_error_message(job.bag, err))


def _preview(job: _Job) -> BagChange:
    from contact_viewer.labels.edits import replace_auto_segments
    from contact_viewer.labels.schema import Edit
    from contact_viewer.segments.params import ALGORITHM_VERSION, SegmentationParams
    from contact_viewer.session.analysis import analyze
    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.label_file import labels_from_analysis, reading_of
    from contact_viewer.session.settings import SessionSettings

    source = job.source
    params = SegmentationParams().replace(**dict(source.params))  # ParameterError
    base = job.session.analysis_for(job.bag)
    session = BagSession.open(job.bag, SessionSettings(
        read=job.read, analysis=base, labels_dir=job.session.labels_dir))
    path = session.label_file
    from contact_viewer.session.edit_lock import lock_holder

    holder = lock_holder(path)  # a probe: creates and takes nothing
    if holder is not None:
        return BagChange(bag=job.bag, status="skipped", label_file=path,
                         note=_held_note(holder.describe()))
    stored = session.stored_labels
    settings = replace(base, params=params, preset=source.preset,
                       label=stored.label if stored is not None else base.label)
    analysis = analyze(session.data, settings)
    edit = Edit(APPLY_OP, {"from_bag": str(source.bag), "from_label_file": str(source.label_file),
                           "from_saved_at": source.saved_at, "preset": source.preset,
                           "params": params.to_dict()}, job.user, job.time)
    after: LabelFile | None
    if stored is None:
        after = labels_from_analysis(job.bag, session.fingerprint, analysis, settings,
                                     session.data).replace(history=(edit,))
        status: ChangeStatus = "new"
        old: tuple[Segment, ...] = ()
    else:
        old = stored.segments
        segments = replace_auto_segments(old, analysis.segments,
                                         min_duration_s=params.delta_min_s)
        after = stored.replace(
            segments=segments, params=params.to_dict(), preset=source.preset,
            algorithm_version=ALGORITHM_VERSION, reading=reading_of(session.data, settings),
            history=(*stored.history, edit), updated_at=job.time)
        # Compared once rounded as the file keeps them (microseconds).
        same = after.segments == old and dict(stored.params) == params.to_dict()
        status = "same" if same else "change"
        after = None if same else after
    new = after.segments if after is not None else old
    added, removed, moved = interval_changes(old, new)
    return BagChange(bag=job.bag, status=status, label_file=path, added=added,
                     removed=removed, moved_s=moved, n_before=sum(s.contact for s in old),
                     n_after=sum(s.contact for s in new),
                     n_manual=sum(s.source == "manual" for s in new), before=stored,
                     after=after)


# -- the calls --------------------------------------------------------------------------------

def preview_params(source_bag: Path, targets: Sequence[Path],
                   settings: ApplySettings | None = None,
                   progress: Progress | None = None) -> ParamsPreview:
    """What writing ``source_bag``'s parameters into the label files of ``targets`` would
    change; nothing is written.

    Args:
        source_bag: the bag whose label file holds the parameters.
        targets: bags and folders (searched recursively); the bags of the chosen embodiment
            are the targets (``settings.embodiment``), the source bag itself never is.
        settings: see :class:`ApplySettings`.
        progress: hears of each bag as it finishes (``begin(n, "preview")``).

    Raises:
        BagError, LabelFileError: the source bag or its label file cannot be used.
        ParameterError: the source's parameters are out of range.
        ConfigError: an executor that cannot start.
    """
    from contact_viewer.labels.values import utc_now
    from contact_viewer.segments.params import SegmentationParams
    from contact_viewer.session.analysis import embodiment_from_filename
    from contact_viewer.session.label_file import current_user

    settings = settings or ApplySettings()
    progress = progress or Progress()
    source = read_source(source_bag, settings.session.labels_dir)
    SegmentationParams().replace(**dict(source.params))  # out of range: before any bag
    found, failures = discover(targets, progress)
    wanted = settings.embodiment or source.embodiment
    me = source.bag.resolve()
    bags, excluded = [], []
    for bag in found:
        if bag.resolve() == me:
            continue
        if wanted == "any" or embodiment_from_filename(bag) == wanted:
            bags.append(bag)
        else:
            excluded.append(bag)
    now = utc_now()
    user = settings.user or current_user()
    jobs = [_Job(bag, source, settings.session, settings.session.read, user, now)
            for bag in bags]
    results: list[BagChange | None] = [None] * len(jobs)
    progress.begin(len(jobs), "preview")

    def done(i: int, change: BagChange) -> None:
        results[i] = change
        if change.status == "error":
            progress.error(change.note or f"{change.bag}: failed")
        progress.advance(str(change.bag), change.status)

    interrupted = False
    try:
        map_bags(preview_one, jobs, settings.executor, done)
    except KeyboardInterrupt:
        interrupted = True
    progress.close()
    return ParamsPreview(source=source, changes=tuple(r for r in results if r is not None),
                         failures=tuple(failures), excluded=tuple(excluded),
                         interrupted=interrupted)


def apply_params(preview: ParamsPreview, *, only: Collection[Path] | None = None,
                 progress: Progress | None = None) -> ParamsPreview:
    """Write the label files ``preview`` computed (those with ``writes``; with ``only``,
    just those of these bags), each under its edit lock, atomically, the old one kept as
    ``.bak``.

    A bag whose label file an editor holds now, or that differs from what the preview
    read, is ``skipped`` with a note; an unwritable one becomes ``error``. Nothing is
    segmented again.

    Returns:
        ``preview`` with ``applied=True`` and each change's ``written`` (or new status).
    """
    from contact_viewer.labels.store import load_labels, save_labels
    from contact_viewer.session.edit_lock import EditLock

    progress = progress or Progress()
    keep = None if only is None else {Path(p).resolve() for p in only}
    todo = {i for i, c in enumerate(preview.changes)
            if c.writes and (keep is None or c.bag.resolve() in keep)}
    progress.begin(len(todo), "write")
    out: list[BagChange] = []
    for i, change in enumerate(preview.changes):
        if i not in todo:
            out.append(change)
            continue
        after, target = change.after, change.label_file
        assert after is not None and target is not None  # it writes
        lock = EditLock(target, "apply-params")
        try:
            holder = lock.acquire()
            if holder is not None:
                change = replace(change, status="skipped", note=_held_note(holder.describe()))
            elif load_labels(target, expected_fingerprint=after.fingerprint) != change.before:
                change = replace(change, status="skipped", note="its label file changed since "
                                 "the preview: preview again")
            else:
                save_labels(target, after)
                change = replace(change, written=True)
        except LabelFileError as err:
            change = replace(change, status="error", note=str(err), exit_code=err.exit_code)
        finally:
            lock.release()
        if change.status == "skipped":
            progress.warn(f"{change.bag}: {change.note}")
        elif change.status == "error":
            progress.error(change.note or f"{change.bag}: failed")
        progress.advance(str(change.bag), "written" if change.written else change.status)
        out.append(change)
    progress.close()
    return replace(preview, changes=tuple(out), applied=True)


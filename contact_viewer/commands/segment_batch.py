"""Segmenting many bags into their label files, with force as a second opinion.

:func:`segment_one` is the whole job for one bag: read it (audio and force only, no camera
frames), segment the audio, compare with the force sensor, and bring the bag's label file
up to date without ever losing a person's corrections. It returns a picklable
:class:`BagResult`, so ``contact-viewer segment --jobs N`` can run it in worker processes.
The bag is a ``session.BagSession`` (its label file, analysis and force check); the force
part on its own is ``BagSession.force`` (``session.analysis.force_check``).

What happens to the label file (``BagResult.status``):

==========  ===========================================================================
new         there was none; one is written with the automatic intervals
unchanged   it holds exactly what this run would write (intervals, class, preset,
            parameters, algorithm version); it is not touched
updated     it held only automatic intervals and something changed (also the reading it
            records): rewritten, the old version kept as ``.bak``; also used when
            ``overwrite`` replaced manual edits, and when a file with manual edits was made
            from another reading of the audio (its automatic intervals are recomputed with
            its own parameters, its manual ones kept: ``session.label_file.check_labels``)
kept        it has manual edits (an interval with ``source="manual"`` or a non-empty
            history) and was made from this reading of the audio (or records none);
            not touched unless ``overwrite``, and its intervals are reported
error       the bag or its label file could not be used (a corrupt, foreign or newer
            label file is reported and left as it is)
==========  ===========================================================================

With ``write=False`` the status says what *would* happen and nothing is written.

Times are seconds from the bag's first message, the time base of the label file's intervals
as the viewer and ``labels_from_analysis`` use them.
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from contact_viewer.commands.failure import internal_error_message
from contact_viewer.errors import ContactViewerError
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.values import utc_now
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import AnalysisSettings, ForceCheck, ForceSettings
from contact_viewer.streams.options import ReadOptions

Status = Literal["new", "unchanged", "updated", "kept", "error"]

#: Every status, in the order a summary lists them.
STATUSES: tuple[Status, ...] = ("new", "unchanged", "updated", "kept", "error")


# -- one bag ----------------------------------------------------------------------------------

@dataclass
class BagResult:
    """What :func:`segment_one` did to one bag (picklable, for worker processes).

    Attributes:
        bag: the bag.
        status: see the module docstring.
        label_file: the bag's label file (existing or where it went / would go), or None
            when the bag failed before it was known.
        document: the bag's ``contact-viewer segment --json`` object (None on error).
        segments: the intervals reported: the label file's when it is kept, else the
            automatic ones; seconds from the bag's first message.
        force: the force comparison, or None without force data.
        warnings: what reading and analysis noticed.
        error: the one-line error message when ``status == "error"``.
        exit_code: the error's exit status (0 unless ``status == "error"``).
        traceback: the formatted traceback of an error (shown with ``--debug``).
    """

    bag: Path
    status: Status
    label_file: Path | None = None
    document: dict[str, Any] | None = None
    segments: tuple[Segment, ...] = ()
    force: ForceCheck | None = None
    warnings: list[str] = field(default_factory=list)
    error: str | None = None
    exit_code: int = 0
    traceback: str | None = None

    @property
    def n_intervals(self) -> int:
        return len(self.segments)

    @property
    def contact_s(self) -> float:
        """Total contact time of the reported intervals, seconds."""
        return float(sum(s.duration_s for s in self.segments if s.contact))

    @property
    def disagreement_s(self) -> float | None:
        """Seconds of force-vs-audio disagreement, None without force data."""
        return None if self.force is None else self.force.disagreement_s


def _same_content(a: LabelFile, b: LabelFile) -> bool:
    if a.reading is None or b.reading is None:
        same_reading = a.reading is b.reading
    else:
        same_reading = not a.reading.changes_to(b.reading)
    return (a.segments == b.segments and a.label == b.label and a.preset == b.preset
            and dict(a.params) == dict(b.params) and a.algorithm_version == b.algorithm_version
            and same_reading)


def error_result(bag: Path, err: BaseException, *, label_file: Path | None = None) -> BagResult:
    """A ``status="error"`` result for ``err`` (a ContactViewerError or an unexpected one)."""
    if isinstance(err, ContactViewerError):
        message = str(err) if err.path is not None else f"{bag}: {err}"
        code = err.exit_code
    else:
        message = internal_error_message(bag, err)
        code = 1
    tb = "".join(traceback.format_exception(type(err), err, err.__traceback__))
    return BagResult(bag=bag, status="error", label_file=label_file, error=message,
                     exit_code=code, traceback=tb)


def segment_one(
    bag: Path,
    settings: AnalysisSettings,
    read: ReadOptions | None = None,
    *,
    labels_dir: Path | None = None,
    overwrite: bool = False,
    force: ForceSettings | None = None,
    write: bool = True,
) -> BagResult:
    """Segment one bag and bring its label file up to date.

    Args:
        bag: ROS 1 .bag, ROS 2 bag folder, .mcap or .db3.
        settings: segmentation parameters, class override and noise reference.
        read: topics, fallback audio format and clock.
        labels_dir: folder of label files (see ``session.label_file.find_label_file``).
        overwrite: replace a label file even when it holds manual edits (``--force``);
            the previous version is kept as ``.bak``.
        force: force-sensor settings; None uses the defaults (automatic threshold).
        write: False computes everything and writes nothing (``--no-write``).

    Returns:
        A BagResult; failures are returned as ``status="error"`` (never raised), so one bad
        bag does not stop a batch. KeyboardInterrupt is not caught.
    """
    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.edit_lock import take_edit_lock
    from contact_viewer.session.label_file import find_label_file, has_manual_edits
    from contact_viewer.session.settings import SessionSettings

    bag = Path(bag)
    path: Path | None = None
    try:
        path = find_label_file(bag, labels_dir)
        # No frame_sink: frames are skipped, not decoded. A corrupt, foreign or newer label
        # file raises here and is left as it is.
        session = BagSession.open(bag, SessionSettings(
            read=read or ReadOptions(), analysis=settings, labels_dir=labels_dir,
            force=force or ForceSettings()), saves_labels=write)
        data = session.data
        existing = session.stored_labels
        analysis = session.analysis
        fresh = session.new_labels()
        reported = fresh
        notes: list[str] = []
        from_file = False  # the intervals reported are the label file's (manual work kept)
        if existing is None:
            status: Status = "new"
            to_write: LabelFile | None = fresh
        elif has_manual_edits(existing) and not overwrite:
            # Manual work is kept; automatic intervals of another reading are not.
            checked = session.labels
            assert checked is not None  # existing is not None
            notes += checked.warnings
            from_file = True
            if checked.recomputed:
                status, to_write, reported = "updated", checked.doc, checked.doc
            else:
                status, to_write, reported = "kept", None, existing
        elif _same_content(existing, fresh) and not has_manual_edits(existing):
            status, to_write, reported = "unchanged", None, existing
        else:
            status = "updated"
            to_write = fresh.replace(created_by=existing.created_by,
                                     created_at=existing.created_at, updated_at=utc_now())
            if existing.reading is not None and fresh.reading is not None:
                changes = existing.reading.changes_to(fresh.reading)
                if changes:
                    notes.append(f"{path}: made from another reading of the audio "
                                 f"({', '.join(changes)}): its automatic intervals were "
                                 "recomputed for this reading")
        if write and to_write is not None:
            # Not under an open editor (tune, annotate): its next save would undo this one.
            with take_edit_lock(session.label_file, "segment"):
                session.save_labels(to_write)
        session.use_segments(reported.segments)  # force is checked on what is reported
        segments = session.segments
        check = session.force
        warnings = data.warnings + analysis.warnings + notes
        seg = analysis.segmentation
        document: dict[str, Any] = {
            "bag": str(bag),
            "label": reported.label,
            "preset": reported.preset,
            "params": dict(reported.params),
            "thresholds": None if seg is None else {
                "f_noise": seg.f_noise, "f_signal": seg.f_signal, "t_contact": seg.t_contact,
                "t_non_contact": seg.t_non_contact, "contrast_ok": seg.contrast_ok},
            "segments": [{k: v for k, v in s.to_dict().items() if k != "source"}
                         for s in segments],
            "warnings": warnings,
            "reading": None if reported.reading is None else reported.reading.to_dict(),
            "label_file": str(path),
            "status": status,
            "intervals_from": "label_file" if from_file else "analysis",
            "force": None if check is None else check.to_dict(),
        }
        return BagResult(bag=bag, status=status, label_file=path, document=document,
                         segments=segments, force=check, warnings=warnings)
    except ContactViewerError as err:
        return error_result(bag, err, label_file=path)


@dataclass(frozen=True)
class SegmentJob:
    """The arguments of one :func:`segment_one` call, sent to a worker process."""

    bag: Path
    settings: AnalysisSettings
    read: ReadOptions | None = None
    labels_dir: Path | None = None
    overwrite: bool = False
    force: ForceSettings | None = None
    write: bool = True


def run_job(job: SegmentJob) -> BagResult:
    """Run one job (the worker processes' entry point; any failure becomes a result)."""
    try:
        return segment_one(job.bag, job.settings, job.read, labels_dir=job.labels_dir,
                           overwrite=job.overwrite, force=job.force, write=job.write)
    except Exception as err:  # a bug must not take the whole batch down with it
        return error_result(job.bag, err)


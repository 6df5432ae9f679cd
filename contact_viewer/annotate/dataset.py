"""The dataset page's table: one row per bag, from label files and the summary cache only.

No bag is decoded to list it. A row takes its class, contacts, state and review from the
bag's label file (``labels.schema``), its warnings, force/audio disagreement and the reading
last seen from ``session.summary_cache`` (written by ``segment``), and, for a bag with no
label file, its duration from the bag's index (opened, no message read; then cached).

Label-file states (:data:`STATES`):

================  ==========================================================================
none              no label file yet
automatic         only automatic intervals, no edit
edited            a person edited it (a manual interval or a history entry)
reading changed   it was made from another reading of the audio than the one ``segment``
                  last saw (its automatic intervals will be recomputed when it is opened)
held              another editor (``tune``, ``annotate``) holds its lock
unreadable        corrupt, foreign or from a newer schema (the message says which)
================  ==========================================================================

The "review first" order (:data:`REVIEW_RULE`) puts the bags most likely to need a look on
top. Times are seconds; disagreement is seconds where exactly one of audio and force says
contact.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from contact_viewer.errors import ContactViewerError, LabelFileError
from contact_viewer.labels.reading import Reading
from contact_viewer.labels.schema import LabelFile, Review
from contact_viewer.labels.store import load_labels, save_labels
from contact_viewer.labels.values import is_number, utc_now
from contact_viewer.segments.classes import class_from_filename
from contact_viewer.session.analysis import embodiment_from_filename
from contact_viewer.session.edit_lock import lock_holder, take_edit_lock
from contact_viewer.session.label_file import find_label_file, has_manual_edits
from contact_viewer.session.summary_cache import SummaryCache
from contact_viewer.units import NS_PER_S

#: Every label-file state, in the order the page's filter lists them.
STATES: tuple[str, ...] = ("none", "automatic", "edited", "reading changed", "held",
                           "unreadable")
#: The "review first" rule, as the page states it.
REVIEW_RULE = ("review first: held by another editor, unreadable or reading changed; then the "
               "most warnings, the largest audio-force disagreement, the most model errors; "
               "never reviewed before reviewed; then by name")
_URGENT = {"held": 0, "unreadable": 0, "reading changed": 1}


@dataclass(frozen=True)
class BagRow:
    """One bag of the table.

    Attributes:
        bag: the bag.
        label_path: its label file (existing or where a new one goes).
        label: its class (the label file's, else from the file name; None unknown).
        embodiment: ``probe`` or ``robot`` (from the file name).
        duration_s: seconds (the label file's reading, else the bag's index); None unknown.
        size_bytes: the bag's size.
        contacts: contact intervals in the label file (None without one).
        manual: manual intervals in it.
        state: one of :data:`STATES`.
        detail: what the state means here (the holder, the reading's change, the problem).
        warnings: what ``segment`` noticed (empty when it never ran).
        disagreement_s: force/audio disagreement ``segment`` measured (None: no force data
            or not segmented).
        review: who marked it reviewed and when, or None.
        errors: model errors in the evaluation (None without one).
        windows: labelled windows in the evaluation.
    """

    bag: Path
    label_path: Path
    label: str | None
    embodiment: str
    duration_s: float | None
    size_bytes: int
    contacts: int | None = None
    manual: int = 0
    state: str = "none"
    detail: str = ""
    warnings: tuple[str, ...] = ()
    disagreement_s: float | None = None
    review: Review | None = None
    errors: int | None = None
    windows: int | None = None

    @property
    def name(self) -> str:
        return self.bag.name

    def to_json(self, index: int) -> dict[str, Any]:
        return {
            "index": index, "name": self.name, "bag": str(self.bag),
            "label_path": str(self.label_path), "label": self.label,
            "embodiment": self.embodiment, "duration_s": self.duration_s,
            "size_bytes": self.size_bytes, "contacts": self.contacts, "manual": self.manual,
            "state": self.state, "detail": self.detail, "warnings": list(self.warnings),
            "n_warnings": len(self.warnings), "disagreement_s": self.disagreement_s,
            "reviewed_by": self.review.user if self.review else None,
            "reviewed_at": self.review.time if self.review else None,
            "errors": self.errors, "windows": self.windows,
        }


def review_key(row: BagRow) -> tuple[Any, ...]:
    """The sort key of :data:`REVIEW_RULE` (ascending)."""
    return (_URGENT.get(row.state, 2), -len(row.warnings), -(row.disagreement_s or 0.0),
            -(row.errors or 0), row.review is not None, row.name)


def review_order(rows: Sequence[BagRow]) -> list[int]:
    """Indices of ``rows`` in the "review first" order."""
    return sorted(range(len(rows)), key=lambda i: review_key(rows[i]))


def index_duration(bag: Path) -> float | None:
    """The bag's duration from its index (first to last message), seconds; None when the
    index cannot be read (the row then says why when the bag is opened)."""
    from contact_viewer.bag.open import open_bag

    try:
        with open_bag(bag) as opened:
            ns = int(getattr(opened.reader, "duration", 0) or 0)
    except (ContactViewerError, OSError):
        return None
    return ns / NS_PER_S


@dataclass
class DatasetTable:
    """The rows of a dataset, read from its label files and the summary cache.

    Args:
        bags: the bags, in the order found.
        labels_dir: where their label files are (None: beside each bag, as everywhere).
        cache: the summary cache.
        errors: model errors per bag name, None without an evaluation.
        windows: labelled windows per bag name in the evaluation.
    """

    bags: Sequence[Path]
    labels_dir: Path | None
    cache: SummaryCache
    errors: Mapping[str, int] | None = None
    windows: Mapping[str, int] = field(default_factory=dict)
    rows: list[BagRow] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.bags = [Path(b) for b in self.bags]
        if not self.rows:
            self.rows = [self.read_row(b) for b in self.bags]
            self.cache.save()

    def refresh(self, index: int) -> BagRow:
        """Read row ``index`` again (after its bag was edited, reviewed or segmented)."""
        self.rows[index] = self.read_row(self.bags[index])
        self.cache.save()
        return self.rows[index]

    def payload(self, current: int | None = None) -> dict[str, Any]:
        """The table as the page reads it."""
        return {"rows": [r.to_json(i) for i, r in enumerate(self.rows)],
                "review_order": review_order(self.rows), "review_rule": REVIEW_RULE,
                "states": list(STATES), "current": current,
                "evaluation": self.errors is not None}

    def read_row(self, bag: Path) -> BagRow:
        """One bag's row (label file, lock, cache; the bag's index only without a file)."""
        path = find_label_file(bag, self.labels_dir)
        try:
            size = bag.stat().st_size if bag.is_file() else sum(
                p.stat().st_size for p in bag.iterdir() if p.is_file())
        except OSError:
            size = 0
        row = BagRow(bag=bag, label_path=path, label=class_from_filename(bag),
                     embodiment=embodiment_from_filename(bag), duration_s=None, size_bytes=size)
        if self.errors is not None:
            row = replace(row, errors=self.errors.get(bag.name, 0),
                          windows=self.windows.get(bag.name, 0))
        try:
            fp = self.cache.fingerprint(bag)
        except OSError as err:
            return replace(row, state="unreadable", detail=f"{bag}: {err.strerror or err}")
        known = self.cache.get(fp)
        row = replace(row, warnings=tuple(str(w) for w in known.get("warnings") or ()),
                      disagreement_s=_number(known.get("disagreement_s")),
                      duration_s=_number(known.get("duration_s")))
        try:
            doc = load_labels(path, expected_fingerprint=fp.to_dict())
        except LabelFileError as err:
            return replace(row, state="unreadable", detail=str(err))
        if doc is None:
            if row.duration_s is None:
                duration = index_duration(bag)
                if duration is not None:
                    self.cache.put(fp, duration_s=duration)
                row = replace(row, duration_s=duration)
            return self._held(row)
        row = _from_doc(row, doc)
        cached = known.get("reading")
        if doc.reading is not None and isinstance(cached, dict):
            try:
                changes = doc.reading.changes_to(Reading.from_dict(cached))
            except LabelFileError:
                changes = []
            if changes:
                row = replace(row, state="reading changed", detail=", ".join(changes))
        return self._held(row)

    def _held(self, row: BagRow) -> BagRow:
        holder = lock_holder(row.label_path)
        if holder is None or holder.pid == os.getpid():
            return row
        return replace(row, state="held", detail=f"being edited by {holder.describe()}")


def _number(value: object) -> float | None:
    """A cached JSON number as a float; None where the cache holds none (or something else)."""
    return float(value) if is_number(value) else None


def _from_doc(row: BagRow, doc: LabelFile) -> BagRow:
    duration = doc.reading.duration_s if doc.reading is not None else row.duration_s
    return replace(row, label=doc.label, duration_s=duration,
                   contacts=sum(1 for s in doc.segments if s.contact),
                   manual=sum(1 for s in doc.segments if s.source == "manual"),
                   state="edited" if has_manual_edits(doc) else "automatic",
                   review=doc.review)


def mark_reviewed(row: BagRow, user: str, *, reviewed: bool = True) -> LabelFile:
    """Record in ``row``'s label file that ``user`` reviewed it now (or clear the mark).

    Raises:
        LabelFileError: it has no label file yet (open or segment the bag first), it cannot
            be read, or another editor holds it.
    """
    with take_edit_lock(row.label_path, "annotate: marking reviewed"):
        doc = load_labels(row.label_path, expected_fingerprint=None)
        if doc is None:
            raise LabelFileError(f"{row.bag.name} has no label file yet: open it (or run "
                                 "contact-viewer segment) before marking it reviewed",
                                 path=row.label_path)
        new = doc.replace(review=Review(user, utc_now()) if reviewed else None)
        save_labels(row.label_path, new)
        return new

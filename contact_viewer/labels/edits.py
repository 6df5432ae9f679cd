"""Correcting intervals by hand: pure edit functions, and a session with undo and redo.

Every edit takes the intervals (sorted, non-overlapping, seconds) and a time ``t`` in
seconds (where the user clicked), and returns a new tuple; nothing is changed in place. The
interval "at" ``t`` is the one with ``start_s <= t < end_s`` (at a shared boundary the later
interval, the one starting there). Intervals an edit creates or changes get
``source="manual"``. An edit with nothing to act on raises ParameterError saying why, so
the viewer can show the message and the history never holds a no-op.

The class decides contact: ``ambient`` means non-contact, any other label means contact.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from contact_viewer.errors import ParameterError
from contact_viewer.labels.reading import Reading
from contact_viewer.labels.schema import Edit, LabelFile
from contact_viewer.labels.values import label_problem, utc_now
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.intervals import subtract_intervals
from contact_viewer.segments.params import ALGORITHM_VERSION, SegmentationParams
from contact_viewer.segments.segment import Segment

Segments = tuple[Segment, ...]

#: Shortest interval an edit may leave, seconds. Shorter pieces cannot be seen or heard in
#: the viewer and would be rounded away by the label file's microsecond times.
MIN_DURATION_S = 1e-3


def _manual(seg: Segment, **changes: Any) -> Segment:
    return dataclasses.replace(seg, source="manual", **changes)


def _describe(seg: Segment) -> str:
    return f"{seg.label} [{seg.start_s:.3f}, {seg.end_s:.3f}] s"


def index_at(segs: Segments, t: float) -> int | None:
    """Index of the interval with ``start_s <= t < end_s``, else of one ending exactly at
    ``t`` (so the end of the last interval still selects it); None in a gap."""
    for i, seg in enumerate(segs):
        if seg.start_s <= t < seg.end_s:
            return i
    for i, seg in enumerate(segs):
        if seg.end_s == t:
            return i
    return None


def _require_at(segs: Segments, t: float, action: str) -> int:
    i = index_at(segs, t)
    if i is None:
        raise ParameterError(f"cannot {action}: no interval at t={t:.3f} s{_nearest_hint(segs, t)}")
    return i


def _nearest_hint(segs: Segments, t: float) -> str:
    if not segs:
        return " (there are no intervals)"
    nearest = min(segs, key=lambda s: min(abs(s.start_s - t), abs(s.end_s - t)))
    return f" (nearest: {_describe(nearest)})"


def _check_t(t: float) -> float:
    # numbers.Real admits NumPy scalars, which is what a viewer's time cursor often is.
    if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
        raise ParameterError(f"t={t!r} must be a finite time in seconds")
    return float(t)


def _check_label(label: str) -> str:
    problem = label_problem(label)
    if problem is not None:
        raise ParameterError(problem)
    return label


def split_at(segs: Segments, t: float) -> Segments:
    """Split the interval at ``t`` into ``[start, t]`` and ``[t, end]`` (same class)."""
    t = _check_t(t)
    i = _require_at(segs, t, "split")
    seg = segs[i]
    if t - seg.start_s < MIN_DURATION_S or seg.end_s - t < MIN_DURATION_S:
        raise ParameterError(
            f"cannot split {_describe(seg)} at t={t:.3f} s: each part must last at least "
            f"{MIN_DURATION_S * 1e3:g} ms"
        )
    return (*segs[:i], _manual(seg, end_s=t), _manual(seg, start_s=t), *segs[i + 1:])


def delete_at(segs: Segments, t: float) -> Segments:
    """Remove the interval at ``t`` (its time then belongs to no interval)."""
    t = _check_t(t)
    i = _require_at(segs, t, "delete")
    return segs[:i] + segs[i + 1:]


def merge_with_next(segs: Segments, t: float) -> Segments:
    """Join the interval at ``t`` with the next one, covering the gap between them.

    The result keeps the class (and contact) of the interval at ``t``: merging a contact
    interval with a following ambient one makes the whole span contact.
    """
    t = _check_t(t)
    i = _require_at(segs, t, "merge")
    if i + 1 >= len(segs):
        raise ParameterError(f"cannot merge {_describe(segs[i])}: it is the last interval")
    merged = _manual(segs[i], end_s=segs[i + 1].end_s)
    return (*segs[:i], merged, *segs[i + 2:])


def set_start_at(segs: Segments, t: float) -> Segments:
    """Move a start to ``t``: of the interval at ``t`` (shrinking it), or, when ``t`` is in a
    gap, of the next interval (growing it back to ``t``).

    The new start is clamped to the previous interval's end, so intervals never overlap.
    """
    t = _check_t(t)
    i = index_at(segs, t)
    if i is not None and segs[i].end_s == t:
        i = None  # t at the very end of an interval: its start cannot move there
    if i is None:
        later = [j for j, seg in enumerate(segs) if seg.start_s > t]
        if not later:
            raise ParameterError(
                f"cannot set a start at t={t:.3f} s: no interval contains t or starts after it"
                f"{_nearest_hint(segs, t)}"
            )
        i = later[0]
    seg = segs[i]
    floor = segs[i - 1].end_s if i > 0 else float("-inf")
    new_start = max(t, floor)
    if seg.end_s - new_start < MIN_DURATION_S:
        raise ParameterError(
            f"cannot start {_describe(seg)} at t={t:.3f} s: it would last less than "
            f"{MIN_DURATION_S * 1e3:g} ms (delete it instead)"
        )
    if new_start == seg.start_s:
        raise ParameterError(f"{_describe(seg)} already starts at {new_start:.3f} s")
    return (*segs[:i], _manual(seg, start_s=new_start), *segs[i + 1:])


def set_end_at(segs: Segments, t: float) -> Segments:
    """Move an end to ``t``: of the interval at ``t`` (shrinking it), or, when ``t`` is in a
    gap, of the previous interval (growing it up to ``t``).

    The new end is clamped to the next interval's start, so intervals never overlap.
    """
    t = _check_t(t)
    # Here the interval at t is the one with start < t <= end: at a shared boundary the
    # earlier one, whose end is what sits there.
    candidates = [j for j, seg in enumerate(segs) if seg.start_s < t <= seg.end_s]
    if candidates:
        i = candidates[0]
    else:
        earlier = [j for j, seg in enumerate(segs) if seg.end_s < t]
        if not earlier:
            raise ParameterError(
                f"cannot set an end at t={t:.3f} s: no interval contains t or ends before it"
                f"{_nearest_hint(segs, t)}"
            )
        i = earlier[-1]
    seg = segs[i]
    ceiling = segs[i + 1].start_s if i + 1 < len(segs) else float("inf")
    new_end = min(t, ceiling)
    if new_end - seg.start_s < MIN_DURATION_S:
        raise ParameterError(
            f"cannot end {_describe(seg)} at t={t:.3f} s: it would last less than "
            f"{MIN_DURATION_S * 1e3:g} ms (delete it instead)"
        )
    if new_end == seg.end_s:
        raise ParameterError(f"{_describe(seg)} already ends at {new_end:.3f} s")
    return (*segs[:i], _manual(seg, end_s=new_end), *segs[i + 1:])


def relabel_at(segs: Segments, t: float, label: str) -> Segments:
    """Give the interval at ``t`` the class ``label`` (``ambient`` makes it non-contact,
    any other class contact)."""
    t = _check_t(t)
    label = _check_label(label)
    i = _require_at(segs, t, "relabel")
    seg = segs[i]
    if seg.label == label:
        raise ParameterError(f"{_describe(seg)} is already labelled {label!r}")
    return (*segs[:i], _manual(seg, label=label, contact=label != AMBIENT), *segs[i + 1:])


def flip_contact_at(segs: Segments, t: float, bag_label: str) -> Segments:
    """Turn the interval at ``t`` from contact into non-contact (class ``ambient``) or back
    into contact with the bag's class ``bag_label``."""
    t = _check_t(t)
    i = _require_at(segs, t, "flip contact")
    seg = segs[i]
    if seg.contact:
        return (*segs[:i], _manual(seg, contact=False, label=AMBIENT), *segs[i + 1:])
    _check_label(bag_label)
    if bag_label == AMBIENT:
        raise ParameterError(
            f"cannot make {_describe(seg)} contact with the bag's class, which is ambient: "
            f"relabel it with a contact class instead"
        )
    return (*segs[:i], _manual(seg, contact=True, label=bag_label), *segs[i + 1:])


def add_interval(segs: Segments, start_s: float, end_s: float, label: str) -> Segments:
    """Insert a new interval ``[start_s, end_s]`` (seconds) of class ``label`` into a gap."""
    start_s, end_s = _check_t(start_s), _check_t(end_s)
    label = _check_label(label)
    if end_s - start_s < MIN_DURATION_S:
        raise ParameterError(
            f"cannot add [{start_s:.3f}, {end_s:.3f}] s: the end must be at least "
            f"{MIN_DURATION_S * 1e3:g} ms after the start"
        )
    for seg in segs:
        if seg.start_s < end_s and start_s < seg.end_s:
            raise ParameterError(
                f"cannot add [{start_s:.3f}, {end_s:.3f}] s: it overlaps {_describe(seg)}"
            )
    new = Segment(start_s, end_s, label != AMBIENT, label, "manual")
    return tuple(sorted((*segs, new), key=lambda s: s.start_s))


#: How far from an edge, seconds, ``t`` may be and still name it (a label file keeps
#: microseconds; a page sends back the times it was given).
EDGE_TOLERANCE_S = 1e-6


def move_edge(segs: Segments, t: float, to: float) -> Segments:
    """Move the edge at ``t`` to ``to`` (seconds): the end of the interval ending there and
    the start of the one starting there (both, where two intervals share the boundary, so
    they stay adjacent). An edge moved into its neighbour across a gap trims the neighbour
    (the edge moved by hand wins), and each changed interval keeps at least
    :data:`MIN_DURATION_S`: intervals never overlap and none is removed.
    """
    t, to = _check_t(t), _check_t(to)
    ending = [i for i, s in enumerate(segs) if abs(s.end_s - t) <= EDGE_TOLERANCE_S][:1]
    starting = [i for i, s in enumerate(segs) if abs(s.start_s - t) <= EDGE_TOLERANCE_S][:1]
    if not ending and not starting:
        raise ParameterError(f"no interval starts or ends at t={t:.6f} s{_nearest_hint(segs, t)}")
    # The interval before the edge (ending there, or the one before the one starting there)
    # and the one after it: the edge stays inside both.
    before = ending[0] if ending else starting[0] - 1
    after = starting[0] if starting else ending[0] + 1
    low = segs[before].start_s + MIN_DURATION_S if before >= 0 else float("-inf")
    high = segs[after].end_s - MIN_DURATION_S if after < len(segs) else float("inf")
    new = min(max(to, low), high)
    if abs(new - t) <= EDGE_TOLERANCE_S:
        raise ParameterError(f"the edge at {t:.3f} s cannot move towards {to:.3f} s")
    out = list(segs)
    if before >= 0 and (ending or new < segs[before].end_s):
        out[before] = _manual(segs[before], end_s=new)
    if after < len(segs) and (starting or new > segs[after].start_s):
        out[after] = _manual(segs[after], start_s=new)
    return tuple(out)

def replace_auto_segments(
    segs: Segments, new_auto: Iterable[Segment], *, min_duration_s: float = 0.0
) -> Segments:
    """Replace the auto intervals of ``segs`` by ``new_auto``, keeping every manual one.

    Manual intervals win where they overlap: a new auto interval is cut where a manual one
    lies, and pieces shorter than ``min_duration_s`` (seconds; pass the segmentation's
    ``delta_min_s``, which it would not have produced either) are dropped.
    """
    manual = [seg for seg in segs if seg.source == "manual"]
    taken = [(seg.start_s, seg.end_s) for seg in manual]
    kept: list[Segment] = list(manual)
    for seg in new_auto:
        for start, end in subtract_intervals([(seg.start_s, seg.end_s)], taken):
            if end - start >= max(min_duration_s, MIN_DURATION_S) or (
                    start == seg.start_s and end == seg.end_s):
                kept.append(dataclasses.replace(seg, start_s=start, end_s=end, source="auto"))
    return tuple(sorted(kept, key=lambda s: s.start_s))


#: The edits ``EditSession.apply`` knows, by the name recorded in the history.
OPS: dict[str, Callable[..., Segments]] = {
    "split": split_at,
    "delete": delete_at,
    "merge_next": merge_with_next,
    "set_start": set_start_at,
    "set_end": set_end_at,
    "relabel": relabel_at,
    "flip_contact": flip_contact_at,
    "add": add_interval,
    "move_edge": move_edge,
}

# Arguments the session fills in itself rather than take from the caller.
_IMPLICIT_ARGS = {"segs", "bag_label"}


class EditSession:
    """The document being corrected, with undo and redo.

    Each state is a whole immutable LabelFile, so undo and redo are exact and cheap
    (intervals are shared, not copied). Applying an edit appends an Edit to the document's
    history; undoing it returns to the previous document, whose history does not hold it,
    so a saved file's history always explains exactly the intervals it holds.

    Args:
        doc: the document to start from (as loaded, or freshly segmented).
        user: name recorded in each Edit.
        clock: returns the ISO-8601 UTC time recorded with each edit (default: now).
    """

    def __init__(self, doc: LabelFile, user: str, *, clock: Callable[[], str] = utc_now) -> None:
        if not user:
            raise ParameterError("user must be a non-empty name")
        self._doc = doc
        self._user = user
        self._clock = clock
        self._undo: list[LabelFile] = []
        self._redo: list[LabelFile] = []
        self._saved: LabelFile | None = doc

    @property
    def doc(self) -> LabelFile:
        """The current document."""
        return self._doc

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    @property
    def dirty(self) -> bool:
        """Whether the current document differs from the one last marked saved."""
        return self._doc is not self._saved

    def mark_saved(self) -> None:
        """Record that the current document has been written (after ``save_labels``)."""
        self._saved = self._doc

    def apply(self, op_name: str, **args: Any) -> LabelFile:
        """Apply the edit ``op_name`` (a key of ``OPS``) with keyword ``args``; return the
        new document.

        The bag's class is passed to ``flip_contact`` from the document itself.

        Raises:
            ParameterError: unknown edit, missing or unknown arguments, or nothing to act on.
        """
        try:
            fn = OPS[op_name]
        except KeyError as err:
            raise ParameterError(
                f"unknown edit {op_name!r}; known: {', '.join(OPS)}"
            ) from err
        wanted = [name for name in inspect.signature(fn).parameters if name not in _IMPLICIT_ARGS]
        unknown = sorted(set(args) - set(wanted))
        missing = [name for name in wanted if name not in args]
        if unknown or missing:
            raise ParameterError(
                f"edit {op_name!r} takes {', '.join(wanted)}"
                + (f"; unknown: {', '.join(unknown)}" if unknown else "")
                + (f"; missing: {', '.join(missing)}" if missing else "")
            )
        # Plain floats in the history: NumPy scalars are not JSON values.
        args = {k: float(v) if isinstance(v, numbers.Real) and not isinstance(v, bool) else v
                for k, v in args.items()}
        call_args = dict(args)
        if "bag_label" in inspect.signature(fn).parameters:
            call_args["bag_label"] = self._doc.label
        segments = fn(self._doc.segments, **call_args)
        return self._push(op_name, args, segments=segments)

    def replace_auto(
        self,
        new_auto_segments: Iterable[Segment],
        params: SegmentationParams,
        preset: str | None,
        *,
        reading: Reading | None = None,
    ) -> LabelFile:
        """Swap in a new segmentation (after the thresholds changed), keeping manual work.

        New auto intervals replace the old auto ones; manual intervals are kept and win
        where they overlap (see ``replace_auto_segments``). The parameters, preset and
        algorithm version are stored (and ``reading``, the reading of the audio the new
        intervals come from, when given), and the change is one undoable edit.
        """
        segments = replace_auto_segments(
            self._doc.segments, new_auto_segments, min_duration_s=params.delta_min_s
        )
        changes: dict[str, Any] = {} if reading is None else {"reading": reading}
        return self._push(
            "replace_auto", {"preset": preset, "params": params.to_dict()},
            segments=segments, preset=preset, params=params.to_dict(),
            algorithm_version=ALGORITHM_VERSION, **changes,
        )

    def undo(self) -> LabelFile:
        """Return to the document before the last edit. Raises ParameterError if none."""
        if not self._undo:
            raise ParameterError("nothing to undo")
        self._redo.append(self._doc)
        self._doc = self._undo.pop()
        return self._doc

    def redo(self) -> LabelFile:
        """Re-apply the last undone edit. Raises ParameterError if none."""
        if not self._redo:
            raise ParameterError("nothing to redo")
        self._undo.append(self._doc)
        self._doc = self._redo.pop()
        return self._doc

    def _push(self, op: str, args: Mapping[str, Any], **changes: Any) -> LabelFile:
        now = self._clock()
        edit = Edit(op, dict(args), self._user, now)
        new = self._doc.replace(history=(*self._doc.history, edit), updated_at=now, **changes)
        self._undo.append(self._doc)
        self._redo.clear()
        self._doc = new
        return new

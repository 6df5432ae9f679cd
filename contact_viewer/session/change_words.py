"""A tune session's changes in the user's words (``session.tuning``'s messages).

Times are seconds from the bag's start (the ``time`` timeline the layouts show, and the
label file's); thresholds in the envelope's unit, 4 significant digits.
"""

from __future__ import annotations

from contact_viewer.labels.edits import index_at
from contact_viewer.labels.schema import Edit
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import Segment, SegmentationResult
from contact_viewer.units import span_text

#: The names a user types for the edits of the history (``merge_next`` is ``merge``).
_EDIT_NAMES = {"merge_next": "merge", "set_start": "start", "set_end": "end",
               "flip_contact": "flip", "move_edge": "move"}


def span(seg: Segment) -> str:
    """``3.000-5.500 s``: an interval's times, seconds from the bag's start (``-0.190 to
    0.610 s`` when it starts before the bag's first message; see ``units.span_text``)."""
    return span_text(seg.start_s, seg.end_s, digits=3)


def describe_edit(edit: Edit, before: tuple[Segment, ...]) -> str:
    """An edit at a time (``split``, ``relabel``, ...; a history entry) made on the intervals
    ``before``, in the user's words: what it did to which interval.

    ``relabel 3.000-5.500 s twig -> leaf``, ``split leaf 3.000-5.500 s at 4.000 s``,
    ``delete leaf 3.000-5.500 s``, ``merge leaf 3.000-4.000 s with ambient 4.000-9.000 s``,
    ``start of leaf 3.000-5.500 s -> 2.900 s``, ``flip 3.000-5.500 s leaf -> ambient``;
    times in seconds from the bag's start.
    """
    name = _EDIT_NAMES.get(edit.op, edit.op)
    t = edit.args.get("t")
    if not isinstance(t, (int, float)):
        return name
    if edit.op == "move_edge":  # ``move edge 3.000 s -> 2.950 s``
        return f"move edge {t:.3f} s -> {float(edit.args.get('to', t)):.3f} s"
    i = index_at(before, float(t))
    if edit.op == "set_end":  # the interval ending at or around t (see labels.edits)
        i = next((j for j, s in enumerate(before) if s.start_s < t <= s.end_s), i)
    seg = before[i] if i is not None else None
    where = f"at {t:.3f} s"
    if seg is None:
        return f"{name} {where}"
    what = f"{seg.label} {span(seg)}"
    if edit.op == "relabel":
        return f"relabel {span(seg)} {seg.label} -> {edit.args.get('label')}"
    if edit.op == "flip_contact":
        to = AMBIENT if seg.contact else "contact"
        return f"flip {span(seg)} {seg.label} -> {to}"
    if edit.op == "split":
        return f"split {what} {where}"
    if edit.op == "merge_next" and i is not None and i + 1 < len(before):
        nxt = before[i + 1]
        return f"merge {what} with {nxt.label} {span(nxt)}"
    if edit.op in ("set_start", "set_end"):
        side = "start" if edit.op == "set_start" else "end"
        return f"{side} of {what} -> {t:.3f} s"
    return f"{name} {what}"


def describe_params(old: SegmentationParams, new: SegmentationParams,
                    old_result: SegmentationResult, new_result: SegmentationResult, *,
                    preset: str | None = None) -> str:
    """A parameter change in the user's words, with the thresholds (envelope units) it
    moved: ``alpha_offset 0.2 -> 0.3: thresholds T_contact 0.0213 -> 0.0301, T_non-contact
    0.0107 -> 0.0151`` (a threshold that did not move is left out, ``thresholds unchanged
    (...)`` when neither did); ``preset paper (...): ...`` when ``preset`` names the preset
    loaded."""
    changed = [f"{k} {v:g} -> {new.to_dict()[k]:g}" for k, v in old.to_dict().items()
               if new.to_dict()[k] != v]
    head = ", ".join(changed) or "parameters unchanged"
    if preset is not None:
        head = f"preset {preset} ({head})"
    pairs = (("T_contact", old_result.t_contact, new_result.t_contact),
             ("T_non-contact", old_result.t_non_contact, new_result.t_non_contact))
    moved = [f"{n} {a:.4g} -> {b:.4g}" for n, a, b in pairs if f"{a:.4g}" != f"{b:.4g}"]
    if not moved:
        return f"{head}: thresholds unchanged (" + ", ".join(
            f"{n} {a:.4g}" for n, a, _ in pairs) + ")"
    return f"{head}: thresholds " + ", ".join(moved)

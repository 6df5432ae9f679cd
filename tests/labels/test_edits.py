"""Interval edits and the undoable edit session."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from contact_viewer.errors import ParameterError
from contact_viewer.labels.edits import (
    MIN_DURATION_S,
    OPS,
    EditSession,
    add_interval,
    delete_at,
    flip_contact_at,
    index_at,
    merge_with_next,
    move_edge,
    relabel_at,
    replace_auto_segments,
    set_end_at,
    set_start_at,
    split_at,
)
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.values import segments_problem
from contact_viewer.segments.params import PRESETS
from contact_viewer.segments.segment import Segment

MakeDoc = Callable[..., LabelFile]

A = Segment(0.0, 1.5, False, "ambient")
B = Segment(1.5, 4.25, True, "leaf")
C = Segment(5.0, 6.0, False, "ambient")
D = Segment(6.0, 9.5, True, "leaf", "manual")
SEGS = (A, B, C, D)


def test_index_at_prefers_the_interval_starting_at_a_shared_boundary() -> None:
    assert index_at(SEGS, 1.5) == 1
    assert index_at(SEGS, 0.0) == 0
    assert index_at(SEGS, 4.25) == 1  # end of B, in front of a gap
    assert index_at(SEGS, 9.5) == 3  # end of the last interval
    assert index_at(SEGS, 4.5) is None


def test_split() -> None:
    out = split_at(SEGS, 2.0)
    assert out[1:3] == (Segment(1.5, 2.0, True, "leaf", "manual"),
                        Segment(2.0, 4.25, True, "leaf", "manual"))
    assert out[0] == A and out[3:] == (C, D)


@pytest.mark.parametrize("t", [1.5, 4.5, 4.25, 1.5 + MIN_DURATION_S / 2, -1.0])
def test_split_needs_an_interior_point(t: float) -> None:
    with pytest.raises(ParameterError, match="cannot split"):
        split_at(SEGS, t)


def test_delete() -> None:
    assert delete_at(SEGS, 2.0) == (A, C, D)
    with pytest.raises(ParameterError, match=r"no interval at t=4\.500 s \(nearest: leaf"):
        delete_at(SEGS, 4.5)
    with pytest.raises(ParameterError, match="there are no intervals"):
        delete_at((), 1.0)


def test_merge_with_next_covers_the_gap_and_keeps_the_first_class() -> None:
    out = merge_with_next(SEGS, 2.0)
    assert out == (A, Segment(1.5, 6.0, True, "leaf", "manual"), D)
    with pytest.raises(ParameterError, match="last interval"):
        merge_with_next(SEGS, 7.0)


def test_set_start_inside_shrinks() -> None:
    out = set_start_at(SEGS, 2.0)
    assert out[1] == Segment(2.0, 4.25, True, "leaf", "manual")


def test_set_start_in_a_gap_grows_the_next_interval() -> None:
    out = set_start_at(SEGS, 4.5)
    assert out[2] == Segment(4.5, 6.0, False, "ambient", "manual")
    assert segments_problem(out) is None


def test_set_start_is_clamped_and_refuses_no_ops() -> None:
    with pytest.raises(ParameterError, match="already starts"):
        set_start_at(SEGS, 1.5)
    with pytest.raises(ParameterError, match="no interval contains t or starts after"):
        set_start_at(SEGS, 10.0)
    with pytest.raises(ParameterError, match="less than"):
        set_start_at(SEGS, 4.25 - MIN_DURATION_S / 2)


def test_set_end_inside_shrinks_and_in_a_gap_grows() -> None:
    assert set_end_at(SEGS, 3.0)[1] == Segment(1.5, 3.0, True, "leaf", "manual")
    assert set_end_at(SEGS, 4.75)[1] == Segment(1.5, 4.75, True, "leaf", "manual")
    assert set_end_at(SEGS, 12.0)[3] == Segment(6.0, 12.0, True, "leaf", "manual")
    with pytest.raises(ParameterError, match="already ends"):
        set_end_at(SEGS, 4.25)
    with pytest.raises(ParameterError, match="no interval contains t or ends before"):
        set_end_at(SEGS, -1.0)


def test_set_end_at_a_shared_boundary_moves_the_earlier_interval() -> None:
    with pytest.raises(ParameterError, match="already ends"):
        set_end_at(SEGS, 6.0)  # C ends at 6.0 where D starts: nothing to move


def test_move_edge_moves_a_shared_boundary_on_both_sides() -> None:
    out = move_edge(SEGS, 1.5, 1.2)
    assert (out[0].end_s, out[1].start_s) == (1.2, 1.2)
    assert out[0].source == out[1].source == "manual"
    assert out[2:] == SEGS[2:]
    assert move_edge(SEGS, 1.5 + 1e-7, 2.0)[1].start_s == 2.0  # a label file's microseconds


def test_move_edge_across_a_gap_trims_the_neighbour() -> None:
    assert move_edge(SEGS, 4.25, 4.8)[1:3] == (dataclasses.replace(B, end_s=4.8, source="manual"), C)
    out = move_edge(SEGS, 4.25, 5.5)  # B's end into C: C starts there
    assert (out[1].end_s, out[2].start_s, out[2].source) == (5.5, 5.5, "manual")
    assert move_edge(SEGS, 4.25, 7.0)[2].start_s == pytest.approx(6.0 - MIN_DURATION_S)  # C kept
    out = move_edge(SEGS, 5.0, 3.0)  # C's start back into B
    assert (out[1].end_s, out[2].start_s) == (3.0, 3.0)
    assert move_edge(SEGS, 1.5, 0.0)[0].end_s == pytest.approx(MIN_DURATION_S)  # A kept


def test_move_edge_refuses_what_is_not_an_edge_or_cannot_move() -> None:
    with pytest.raises(ParameterError, match=r"no interval starts or ends at t=2\.000000 s"):
        move_edge(SEGS, 2.0, 2.5)
    with pytest.raises(ParameterError, match="cannot move"):
        move_edge(SEGS, 4.25, 4.25)
    tiny = Segment(0.0, MIN_DURATION_S, False, "ambient")
    with pytest.raises(ParameterError, match="cannot move"):  # tiny cannot get shorter
        move_edge((tiny, Segment(MIN_DURATION_S, 1.0, True, "leaf")), MIN_DURATION_S, 0.0)


def test_relabel_sets_contact_from_the_class() -> None:
    out = relabel_at(SEGS, 2.0, "twig")
    assert out[1] == Segment(1.5, 4.25, True, "twig", "manual")
    out = relabel_at(SEGS, 2.0, "ambient")
    assert out[1] == Segment(1.5, 4.25, False, "ambient", "manual")
    out = relabel_at(SEGS, 0.5, "trunk")
    assert out[0] == Segment(0.0, 1.5, True, "trunk", "manual")
    with pytest.raises(ParameterError, match="already labelled"):
        relabel_at(SEGS, 2.0, "leaf")
    with pytest.raises(ParameterError, match="label"):
        relabel_at(SEGS, 2.0, "leaf\n")


def test_flip_contact() -> None:
    assert flip_contact_at(SEGS, 2.0, "leaf")[1] == Segment(1.5, 4.25, False, "ambient", "manual")
    assert flip_contact_at(SEGS, 0.5, "twig")[0] == Segment(0.0, 1.5, True, "twig", "manual")
    with pytest.raises(ParameterError, match="ambient"):
        flip_contact_at(SEGS, 0.5, "ambient")


def test_add_interval() -> None:
    out = add_interval(SEGS, 4.3, 4.9, "twig")
    assert out[2] == Segment(4.3, 4.9, True, "twig", "manual")
    with pytest.raises(ParameterError, match="overlaps"):
        add_interval(SEGS, 4.0, 4.9, "twig")
    with pytest.raises(ParameterError, match="after the start"):
        add_interval(SEGS, 4.3, 4.3, "twig")


def test_bad_time_is_refused() -> None:
    with pytest.raises(ParameterError, match="finite"):
        split_at(SEGS, float("nan"))


def test_inputs_are_not_changed() -> None:
    before = tuple(SEGS)
    split_at(SEGS, 2.0)
    assert before == SEGS


@st.composite
def interval_lists(draw: st.DrawFn) -> tuple[Segment, ...]:
    n = draw(st.integers(0, 8))
    cuts = sorted(draw(st.lists(st.integers(0, 10_000), min_size=2 * n, max_size=2 * n,
                                unique=True)))
    out = []
    for i in range(n):
        label = draw(st.sampled_from(["leaf", "ambient", "twig"]))
        out.append(Segment(cuts[2 * i] / 1000, cuts[2 * i + 1] / 1000, label != "ambient",
                           label))
    return tuple(out)


#: Generated cases per edit, and how many of them at least must apply the edit (not be
#: refused) for the checks to mean something: half the cases put the time where the edit
#: acts, and typically a third to four fifths of them apply.
EDIT_CASES, EDIT_MIN_APPLIED = 60, 5


@pytest.mark.parametrize("op", sorted(OPS))
def test_every_edit_keeps_intervals_valid(op: str) -> None:
    """Any edit at any time either is refused with a ParameterError or gives valid intervals,
    and enough generated cases apply it that the checks cannot pass by every case being
    refused."""
    applied: list[int] = []
    refused: list[str] = []

    @settings(max_examples=EDIT_CASES, deadline=None)
    @given(segs=interval_lists(), data=st.data())
    def check(segs: tuple[Segment, ...], data: st.DataObject) -> None:
        # Half the times fall where the edit acts (inside an interval; for ``add``, at an
        # interval's end, where a gap may begin), half anywhere.
        if segs and data.draw(st.booleans(), label="where it acts"):
            seg = data.draw(st.sampled_from(segs), label="interval")
            if op == "move_edge":  # it acts on an edge
                time_s = data.draw(st.sampled_from([seg.start_s, seg.end_s]), label="edge")
            else:
                time_s = seg.end_s if op == "add" else data.draw(
                    st.floats(seg.start_s, seg.end_s), label="t")
        else:
            time_s = data.draw(st.integers(-500, 10_500), label="t_ms") / 1000
        length_s = data.draw(st.sampled_from([0.25, 0.01]), label="length") if op == "add" else 0.0
        args: dict[str, object] = {}
        if op == "relabel":
            args["label"] = "trunk"
        if op == "flip_contact":
            args["bag_label"] = "leaf"
        if op == "move_edge":
            args["to"] = time_s + data.draw(st.integers(-3000, 3000), label="by_ms") / 1000
        try:
            out = (add_interval(segs, time_s, time_s + length_s, "trunk") if op == "add"
                   else OPS[op](segs, time_s, **args))
        except ParameterError as err:
            refused.append(str(err))
            return
        applied.append(len(out))
        assert segments_problem(out) is None
        assert out != segs
        assert all(seg.end_s - seg.start_s >= MIN_DURATION_S - 1e-12 for seg in out
                   if seg not in segs)
        # Edited intervals are marked manual; untouched ones are kept as they were.
        assert all(seg.source == "manual" for seg in out if seg not in segs)

    check()
    assert len(applied) >= EDIT_MIN_APPLIED, (
        f"{op}: applied in {len(applied)} cases, refused in {len(refused)}: {refused[:5]}")


# -- session ------------------------------------------------------------------------------

def _clock() -> Callable[[], str]:
    ticks = iter(range(10_000))
    return lambda: f"2025-05-01T10:00:{next(ticks) % 60:02d}.000Z"


def test_session_apply_records_history(make_doc: MakeDoc) -> None:
    session = EditSession(make_doc(), "ana", clock=_clock())
    assert not session.can_undo and not session.can_redo and not session.dirty
    doc = session.apply("split", t=2.0)
    assert doc.history[-1].op == "split"
    assert doc.history[-1].args == {"t": 2.0}
    assert doc.history[-1].user == "ana"
    assert doc.updated_at == doc.history[-1].time
    assert session.dirty and session.can_undo


def test_undo_redo_are_exact(make_doc: MakeDoc) -> None:
    start = make_doc()
    session = EditSession(start, "ana", clock=_clock())
    one = session.apply("relabel", t=2.0, label="twig")
    two = session.apply("delete", t=5.5)
    assert two.segments[1].label == "twig" and len(two.segments) == 3
    assert session.undo() == one
    assert session.undo() == start
    assert not session.can_undo and session.can_redo
    with pytest.raises(ParameterError, match="nothing to undo"):
        session.undo()
    assert session.redo() == one
    assert session.redo() == two
    with pytest.raises(ParameterError, match="nothing to redo"):
        session.redo()


def test_a_new_edit_clears_redo(make_doc: MakeDoc) -> None:
    session = EditSession(make_doc(), "ana", clock=_clock())
    session.apply("split", t=2.0)
    session.undo()
    session.apply("flip_contact", t=2.0)
    assert not session.can_redo
    assert session.doc.segments[1] == Segment(1.5, 4.25, False, "ambient", "manual")
    assert session.doc.history[-1].args == {"t": 2.0}  # the bag's class is implicit


def test_session_refuses_unknown_ops_and_arguments(make_doc: MakeDoc) -> None:
    session = EditSession(make_doc(), "ana")
    with pytest.raises(ParameterError, match="unknown edit 'splt'; known: split"):
        session.apply("splt", t=1.0)
    with pytest.raises(ParameterError, match="unknown: when"):
        session.apply("split", when=1.0)
    with pytest.raises(ParameterError, match="missing: label"):
        session.apply("relabel", t=1.0)
    with pytest.raises(ParameterError, match="no interval"):
        session.apply("delete", t=4.5)
    assert not session.can_undo  # failed edits leave no trace


def test_mark_saved(make_doc: MakeDoc) -> None:
    session = EditSession(make_doc(), "ana")
    session.apply("split", t=2.0)
    session.mark_saved()
    assert not session.dirty
    session.undo()
    assert session.dirty


def test_replace_auto_keeps_manual_intervals(make_doc: MakeDoc) -> None:
    session = EditSession(make_doc(), "ana", clock=_clock())
    session.apply("set_end", t=3.0)  # B becomes manual [1.5, 3.0]
    new_auto = (
        Segment(0.0, 1.0, False, "ambient"),
        Segment(1.2, 6.5, True, "leaf"),  # overlaps manual B and manual D
        Segment(9.6, 12.0, False, "ambient"),
    )
    params = PRESETS["tree_classifier"]
    doc = session.replace_auto(new_auto, params, "tree_classifier")
    assert doc.segments == (
        Segment(0.0, 1.0, False, "ambient", "auto"),
        Segment(1.2, 1.5, True, "leaf", "auto"),
        Segment(1.5, 3.0, True, "leaf", "manual"),
        Segment(3.0, 6.0, True, "leaf", "auto"),
        Segment(6.0, 9.5, True, "leaf", "manual"),
        Segment(9.6, 12.0, False, "ambient", "auto"),
    )
    assert doc.preset == "tree_classifier" and doc.params == params.to_dict()
    assert doc.history[-1].op == "replace_auto"
    session.undo()
    assert session.doc.preset == "paper"


def test_replace_auto_drops_slivers_shorter_than_delta_min() -> None:
    manual = (Segment(1.0, 5.0, True, "leaf", "manual"),)
    new_auto = (Segment(0.5, 5.2, True, "leaf"),)
    assert replace_auto_segments(manual, new_auto, min_duration_s=1.0) == manual
    assert replace_auto_segments(manual, new_auto, min_duration_s=0.0) == (
        Segment(0.5, 1.0, True, "leaf"), manual[0], Segment(5.0, 5.2, True, "leaf"))


def test_numpy_times_are_recorded_as_floats(make_doc: MakeDoc) -> None:
    import numpy as np

    session = EditSession(make_doc(), "ana")
    doc = session.apply("split", t=np.float32(2.0))
    assert doc.history[-1].args == {"t": 2.0}
    assert type(doc.history[-1].args["t"]) is float
    assert LabelFile.from_json(doc.to_json()) == doc

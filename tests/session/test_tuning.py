"""The tune session model (``session.tuning``) on a real bag, with no viewer.

The bag is written as a recorder writes it (4096-sample buffers received when full plus 3 ms
of latency, no AudioInfo, a robot's loud broadband rumble); expectations are the planted
contacts, the times the test edits at and the values it sets, never what the code computed.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from segmentation_oracle import assert_same_result, count_rms_passes
from tuning_session import open_tuning

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.errors import ParameterError, StreamError
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.store import load_labels
from contact_viewer.segments.params import PRESETS
from contact_viewer.segments.segment import segment_audio
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.tuning import (
    STEPS,
    TuneChange,
    TuningSession,
    resolve_param,
)
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

#: How far a found contact boundary may lie from the planted one, seconds.
TOLERANCE_S = 0.1
CLOCK = "2026-01-02T03:04:05+00:00"


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A 15 s robot leaf bag, contacts planted at 3-5.5 s and 9-11.5 s."""
    return write_bag(tmp_path_factory.mktemp("tuning") / "robot_leaf2.bag", BagSpec(
        embodiment="robot", samples_per_message=4096, audio_info=False,
        audio_latency_ns=3_000_000, width=64, height=48, fps=10.0, seed=2))


@pytest.fixture
def session(bag: BagTruth, tmp_path: Path) -> Iterator[TuningSession]:
    yield open_tuning(bag.path, SessionSettings(labels_dir=tmp_path), user="ana", clock=lambda: CLOCK)


def on_disk(session: TuningSession, bag: BagTruth) -> LabelFile:
    doc = load_labels(session.label_path, expected_fingerprint=fingerprint(bag.path).to_dict())
    assert doc is not None
    return doc


def contacts(segments: object) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in segments if s.contact]  # type: ignore[attr-defined]


def assert_planted(bag: BagTruth, found: list[tuple[float, float]]) -> None:
    """Every planted contact is covered by found contacts starting and ending near it."""
    for start, end in bag.contacts_s:
        inside = [(a, b) for a, b in found if start - TOLERANCE_S < a and b < end + TOLERANCE_S]
        assert inside, f"no contact found in the planted {start:.2f}-{end:.2f} s: {found}"
        assert abs(inside[0][0] - start) < TOLERANCE_S and abs(inside[-1][1] - end) < TOLERANCE_S


def test_opening_creates_the_label_file_and_generation_0(session: TuningSession,
                                                          bag: BagTruth) -> None:
    gen = session.generation
    assert gen.number == 0 and session.previous is None
    assert gen.segments == on_disk(session, bag).segments  # created from the automatic intervals
    assert_planted(bag, contacts(gen.segments))
    assert gen.t_non_contact == pytest.approx(PRESETS["paper"].beta_factor * gen.t_contact)
    assert any("created" in note for note in session.notes)


def test_each_change_is_a_new_generation_shown_before_it_is_saved(
        session: TuningSession, bag: BagTruth) -> None:
    seen: list[tuple[TuneChange, float]] = []
    session.listeners.append(
        lambda change: seen.append((change, float(on_disk(session, bag).params["alpha_offset"]))))

    change = session.set_param("alpha", 0.3)
    # In the user's words: the parameter set, from what to what, and the thresholds it moved.
    assert change.kind == "params" and change.what == (
        f"alpha_offset {PRESETS['paper'].alpha_offset:g} -> 0.3: thresholds "
        f"T_contact {change.previous.t_contact:.4g} -> {change.current.t_contact:.4g}, "
        f"T_non-contact {change.previous.t_non_contact:.4g} -> "
        f"{change.current.t_non_contact:.4g}")
    assert (change.previous.number, change.current.number) == (0, 1)
    assert session.previous is change.previous and session.generation is change.current
    # The listener saw the change while the file still held the old parameters.
    assert seen[0][0].current is change.current and seen[0][1] == PRESETS["paper"].alpha_offset
    assert on_disk(session, bag).params["alpha_offset"] == 0.3  # saved once the call returns
    assert change.shown_ms > 0 and change.save_ms > 0
    assert_planted(bag, contacts(change.current.segments))

    change = session.edit("split", 4.0)
    # The interval split is named by its class and times (the planted 3-5.5 s contact).
    assert change.kind == "edit" and change.what.startswith("split leaf ")
    assert change.what.endswith(" s at 4.000 s")
    start, end = (float(v) for v in change.what.split()[2].split("-"))
    assert abs(start - 3.0) < TOLERANCE_S and abs(end - 5.5) < TOLERANCE_S
    assert change.current.number == 2
    # The planted contact 3-5.5 s became two manual halves meeting at 4.0 s.
    halves = [s for s in change.added if s.contact]
    assert [(s.end_s, s.source) for s in halves][:1] == [(4.0, "manual")]
    assert [s.start_s for s in halves][1:] == [4.0]
    assert len(change.removed) == 1 and change.removed[0].start_s < 4.0 < change.removed[0].end_s

    change = session.step_param("beta", +1)
    beta = PRESETS["paper"].beta_factor + STEPS["beta_factor"]
    assert change.current.t_non_contact == pytest.approx(beta * change.current.t_contact)
    assert any(s.end_s == 4.0 and s.source == "manual" for s in change.current.segments)

    undo = session.undo()
    # What was undone, in the words the change had: beta stepped, only T_non-contact moved.
    assert undo.kind == "undo" and undo.current.number == 4
    assert undo.what == (f"undid: beta_factor {PRESETS['paper'].beta_factor:g} -> {beta:g}: "
                         f"thresholds T_non-contact {undo.current.t_non_contact:.4g} -> "
                         f"{change.current.t_non_contact:.4g}")
    assert undo.previous is change.current
    assert undo.current.segments == session.doc.segments == on_disk(session, bag).segments
    assert undo.current.t_non_contact == pytest.approx(
        PRESETS["paper"].beta_factor * undo.current.t_contact)
    redo = session.redo()
    assert redo.current.number == 5 and redo.current.segments == change.current.segments
    assert redo.what == "redid: " + undo.what.removeprefix("undid: ")
    assert [c.current.number for c, _ in seen] == [1, 2, 3, 4, 5]
    assert [e.op for e in on_disk(session, bag).history] == ["replace_auto", "split",
                                                              "replace_auto"]


def test_edits_and_their_undo_say_which_interval_in_seconds(session: TuningSession) -> None:
    session.edit("split", 4.0)
    relabel = session.edit("relabel", 4.5, label="twig")
    # The second half of the planted 3-5.5 s contact: from the split at 4 s to its end.
    words = relabel.what.split()
    assert words[0] == "relabel" and words[2:] == ["s", "leaf", "->", "twig"]
    start, end = (float(v) for v in words[1].split("-"))
    assert start == 4.0 and abs(end - 5.5) < TOLERANCE_S
    assert session.undo().what == f"undid: {relabel.what}"
    assert session.redo().what == f"redid: {relabel.what}"
    merge = session.edit("merge", 3.5)  # the first half with the (relabelled) second one
    first = merge.what.split()[2]
    assert merge.what == f"merge leaf {first} s with twig {words[1]} s"
    assert abs(float(first.split("-")[0]) - 3.0) < TOLERANCE_S and first.endswith("-4.000")
    assert session.undo().what == f"undid: {merge.what}"


def test_move_edge_moves_a_boundary_and_undo_restores_it(session: TuningSession, bag: BagTruth
                                                         ) -> None:
    contact = next(i for i, s in enumerate(session.doc.segments) if s.contact)
    start = session.doc.segments[contact].start_s
    change = session.move_edge(start, 2.9)
    assert change.what == f"move edge {start:.3f} s -> 2.900 s"
    segs = session.doc.segments
    assert segs[contact].start_s == segs[contact - 1].end_s == 2.9
    assert segs[contact].source == "manual" and session.doc.history[-1].op == "move_edge"
    assert on_disk(session, bag).segments[contact].start_s == 2.9
    assert session.undo().what == f"undid: {change.what}"
    assert session.doc.segments[contact].start_s == start


def test_refused_changes_make_no_generation(session: TuningSession, bag: BagTruth) -> None:
    calls: list[TuneChange] = []
    session.listeners.append(calls.append)
    before = on_disk(session, bag)
    for attempt, message in (
            (lambda: session.set_param("alpha", 5.0), "must be in [0, 1]"),
            (lambda: session.set_param("frame_length", 256), "non-tunable"),
            (lambda: session.set_param("alpha", PRESETS["paper"].alpha_offset), "unchanged"),
            (lambda: session.edit("split", 100.0), "no interval at t=100.000 s"),
            (lambda: session.edit("relabel", 4.0), "needs a class"),
            (lambda: session.edit("frobnicate", 4.0), "unknown edit"),
            (session.undo, "nothing to undo")):
        with pytest.raises(ParameterError, match=message.replace("[", r"\[")):
            attempt()
    assert calls == [] and session.generation.number == 0
    assert on_disk(session, bag) == before


def test_presets_steps_and_names(session: TuningSession) -> None:
    assert resolve_param("gamma") == "gamma_squeeze_s" and resolve_param("delta_min") == "delta_min_s"
    change = session.apply_preset("tree_classifier")
    assert change.current.params == PRESETS["tree_classifier"] and session.doc.preset == "tree_classifier"
    change = session.step_param("alpha_offset", -2)
    assert session.params.alpha_offset == pytest.approx(
        PRESETS["tree_classifier"].alpha_offset - 2 * STEPS["alpha_offset"])
    assert session.doc.preset is None  # hand-tuned now


def test_reopening_uses_the_file_and_its_edits(bag: BagTruth, tmp_path: Path) -> None:
    first = open_tuning(bag.path, SessionSettings(labels_dir=tmp_path), user="ana")
    first.set_param("alpha", 0.3)
    first.edit("split", 10.0)
    again = open_tuning(bag.path, SessionSettings(labels_dir=tmp_path), user="bo")
    assert again.params.alpha_offset == 0.3
    assert again.generation.segments == first.generation.segments
    assert any(s.end_s == 10.0 and s.source == "manual" for s in again.generation.segments)


def test_a_bag_without_audio_cannot_be_tuned(bag: BagTruth, tmp_path: Path) -> None:
    """The bag's messages copied byte for byte without its audio topic: refused, naming it."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer

    silent = tmp_path / "noaudio_leaf1.bag"
    with AnyReader([bag.path]) as reader, Writer(silent) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             md5sum=c.digest)
                 for c in reader.connections if c.topic != "/audio"}
        for conn, t_ns, raw in reader.messages():
            if conn.id in conns:
                writer.write(conns[conn.id], t_ns, raw)
    with pytest.raises(StreamError, match="no audio: there is nothing to tune") as caught:
        open_tuning(silent, SessionSettings(labels_dir=tmp_path))
    assert caught.value.path == silent
    assert not list(tmp_path.glob("*.contact.json"))  # no label file made for it


def test_the_model_imports_no_rerun() -> None:
    code = ("import sys, contact_viewer.session.tuning; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'torch')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_threshold_changes_reuse_the_envelope_and_equal_the_full_path(
        session: TuningSession, monkeypatch: pytest.MonkeyPatch) -> None:
    """A threshold's change re-segments from the envelope the bag's analysis computed (no
    pass over the audio), with what segment_audio on the signal gives (the oracle)."""
    passes = count_rms_passes(monkeypatch)
    for name, direction in (("alpha_offset", 1), ("alpha_offset", 1), ("beta_factor", -1),
                            ("delta_min_s", -1), ("gamma_squeeze_s", 1), ("noise_k", -1),
                            ("noise_percentile", 1), ("signal_percentile", -1)):
        session.step_param(name, direction)
    assert passes == []
    session.set_param("smoothing_s", 0.05)  # a new E(t): one pass, once
    session.set_param("alpha_offset", 0.4)
    assert passes == [session.signal.size]
    for change in (session.previous, session.generation):
        assert change is not None
        assert_same_result(change.result, segment_audio(session.signal, session.sample_rate,
                                                 params=change.params, label=session.doc.label))

"""Label files stay true to their reading through the real command line; honest evaluate exits.

The bag is written the way a recorder writes it: 44.1 kHz stereo F32LE with no AudioInfo,
4096-sample buffers received when full plus a few ms of latency. It is segmented first with
the wrong reading (the defaults: S16LE, 22050 Hz, mono), a person adds an interval, and then
each command runs with the right options. Expectations are the planted contacts, the planted
sample count and the manual interval, never what the code computed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow.compute as pc
import pytest

from contact_viewer.cli import main
from contact_viewer.labels.edits import EditSession
from contact_viewer.labels.store import backup_path, label_path, load_labels, save_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

RIGHT = ["--audio-rate", "44100", "--audio-channels", "2", "--audio-format", "F32LE"]
CHANGES = ("format S16LE -> F32LE", "rate 22050 -> 44100 Hz", "channels 1 -> 2")
TOLERANCE_S = 0.15
MANUAL = Segment(0.2, 1.5, True, "twig", "manual")
SMALL: dict[str, Any] = {"width": 64, "height": 48, "fps": 10.0, "duration_s": 8.0,
                         "contacts": ((2.0, 4.0), (5.5, 7.0))}
RECORDER: dict[str, Any] = {"sample_rate": 44100, "channels": 2, "audio_format": "F32LE",
                            "audio_info": False, "samples_per_message": 4096,
                            "audio_receive": "end", "audio_latency_ns": 3_000_000}


def run(*argv: Any) -> tuple[int, str, str]:
    """``contact-viewer ARGV`` in this process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(autouse=True)
def _private(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """No user labels folder, no shared prediction cache, no display."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("reading_cli") / "probe_leaf3.bag",
                     BagSpec(label="leaf", seed=11, **RECORDER, **SMALL))


@pytest.fixture
def bag(tmp_path: Path, original: BagTruth) -> Path:
    """A fresh copy, segmented with the wrong reading, plus a person's twig at 0.2-1.5 s."""
    path = tmp_path / "bags" / original.path.name
    path.parent.mkdir()
    shutil.copy(original.path, path)
    # No AudioInfo: S16LE 22050 Hz mono assumed (a misfit reading, forced).
    status, _, err = run("segment", path, "--force-reading")
    assert status == 0, err
    doc = load_labels(label_path(path), expected_fingerprint=None)
    assert doc is not None and doc.reading is not None and doc.reading.sample_rate_hz == 22050
    session = EditSession(doc, user="ana")
    for seg in doc.segments:  # room for the twig
        if seg.start_s < MANUAL.end_s and MANUAL.start_s < seg.end_s:
            session.apply("delete", t=seg.start_s)
    session.apply("add", start_s=MANUAL.start_s, end_s=MANUAL.end_s, label=MANUAL.label)
    save_labels(label_path(path), session.doc)
    return path


def _assert_planted(truth: BagTruth, segments: tuple[Segment, ...] | list[Segment]) -> None:
    contacts = [s for s in segments if s.contact and s.source == "auto"]
    assert [(round(s.start_s, 1), round(s.end_s, 1)) for s in contacts] == [
        (round(s, 1), round(e, 1)) for s, e in truth.contacts_s], contacts
    for (s, e), seg in zip(truth.contacts_s, contacts, strict=True):
        assert abs(seg.start_s - s) < TOLERANCE_S and abs(seg.end_s - e) < TOLERANCE_S
        assert seg.label == truth.label


def _names_file_and_change(text: str, path: Path) -> None:
    lines = [line for line in text.splitlines() if str(label_path(path)) in line
             and "another reading" in line]
    assert len(lines) == 1, text
    for change in CHANGES:
        assert change in lines[0], lines[0]


def test_segment_with_the_right_reading_recomputes_auto_keeps_manual(
        bag: Path, original: BagTruth) -> None:
    before = label_path(bag).read_bytes()
    status, out, err = run("segment", bag, *RIGHT)
    assert status == 0, err
    _names_file_and_change(out + err, bag)
    assert "manual intervals kept as they were; the file is updated" in out + err
    assert out.splitlines()[-2].endswith("updated")
    doc = load_labels(label_path(bag), expected_fingerprint=None)
    assert doc is not None and doc.reading is not None
    assert (doc.reading.format, doc.reading.sample_rate_hz, doc.reading.channels) == (
        "F32LE", 44100, 2)
    assert doc.reading.duration_s == pytest.approx(original.n_audio_samples / 44100, abs=1e-6)
    assert [s for s in doc.segments if s.source == "manual"] == [MANUAL]
    _assert_planted(original, doc.segments)
    assert [e.op for e in doc.history][-1] == "replace_auto"
    assert backup_path(label_path(bag)).read_bytes() == before  # the previous version kept
    # Run again: made from this reading now, so the person's file is kept as it is.
    status, out, err = run("segment", bag, *RIGHT)
    assert status == 0 and out.splitlines()[-2].endswith("kept")
    assert "another reading" not in out + err


def _lane(rrd: Path) -> list[tuple[float, str]]:
    from rerun.chunk import RrdReader

    from blueprints import paths

    store = RrdReader(rrd).stream().collect()
    table = store.reader(index=paths.TIMELINE, contents=paths.SEGMENTS_AUTO).to_arrow_table()
    name = f"{paths.SEGMENTS_AUTO}:StateChange:state"
    table = table.filter(pc.is_valid(table[name])).sort_by(paths.TIMELINE)
    times = table[paths.TIMELINE].cast("int64").to_pylist()
    states = table[name].to_pylist()  # a list a row; empty where the lane was cleared
    return [(t / 1e9, v[0]) for t, v in zip(times, states, strict=True) if v]


def test_view_shows_the_recomputed_intervals_and_leaves_the_file(
        bag: Path, original: BagTruth, tmp_path: Path) -> None:
    before = label_path(bag).read_bytes()
    rrd = tmp_path / "out.rrd"
    status, _, err = run("view", bag, *RIGHT, "--save", rrd)
    assert status == 0, err
    _names_file_and_change(err, bag)
    assert "the file is left as it is (`contact-viewer segment` with these options" in err
    assert label_path(bag).read_bytes() == before  # view never writes the label file
    lane = _lane(rrd)
    start_s = original.start_ns / 1e9
    leaf = [t - start_s for t, state in lane if state == "leaf"]
    assert len(leaf) == len(original.contacts_s)
    for (s, _), t in zip(original.contacts_s, leaf, strict=True):
        assert abs(t - s) < TOLERANCE_S
    twig = [t - start_s for t, state in lane if state == "twig (manual)"]  # marked manual
    assert twig == [pytest.approx(MANUAL.start_s, abs=1e-6)]


def test_dataset_cuts_windows_from_the_recomputed_intervals(
        bag: Path, original: BagTruth, tmp_path: Path) -> None:
    before = label_path(bag).read_bytes()
    status, _, err = run("dataset", bag, *RIGHT, "--out", tmp_path / "ds")
    assert status == 0, err
    _names_file_and_change(err, bag)
    assert label_path(bag).read_bytes() == before
    with (tmp_path / "ds" / "dataset.csv").open() as f:
        rows = list(csv.DictReader(f))
    leaf = [r for r in rows if r["category"] == "leaf"]
    assert leaf
    for r in leaf:  # every leaf window's centre lies in a planted contact
        centre = (float(r["t_start_s"]) + float(r["t_end_s"])) / 2
        assert any(s - TOLERANCE_S < centre < e + TOLERANCE_S for s, e in original.contacts_s)
    twig = [r for r in rows if r["category"] == "twig"]
    assert twig and all(r["source"] == "manual" for r in twig)


def test_tune_recomputes_and_saves_what_it_shows(
        bag: Path, original: BagTruth, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO("quit\n"))
    status, out, err = run("tune", bag, *RIGHT, "--save", tmp_path / "tune.rrd")
    assert status == 0, err
    _names_file_and_change(out + err, bag)
    assert "manual intervals kept as they were; the file is updated" in out + err
    doc = load_labels(label_path(bag), expected_fingerprint=None)
    assert doc is not None and doc.reading is not None and doc.reading.sample_rate_hz == 44100
    assert [s for s in doc.segments if s.source == "manual"] == [MANUAL]
    _assert_planted(original, doc.segments)


# -- evaluate -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A tiny ``features`` model trained on two probe bags (its quality does not matter)."""
    root = tmp_path_factory.mktemp("reading_model")
    (root / "train").mkdir()
    for i, label in enumerate(("leaf", "twig")):
        write_bag(root / "train" / f"probe_{label}{i + 1}.bag",
                  BagSpec(label=label, seed=20 + i, **{**SMALL, "duration_s": 6.0,
                                                       "contacts": ((1.5, 3.0), (4.0, 5.5))}))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CONTACT_VIEWER_CACHE", str(root / "cache"))
        status, _, err = run("train", root / "train", "--kind", "features", "--out",
                             root / "model", "--epochs", "5", "--val", "0.5", "--allow-missing-class")
    assert status == 0, err
    yield root / "model"


def test_evaluate_scores_a_label_file_of_another_reading_recomputed(
        bag: Path, model: Path, tmp_path: Path) -> None:
    before = label_path(bag).read_bytes()
    status, out, err = run("evaluate", bag, "--model", model, *RIGHT, "--no-viewer",
                           "--out", tmp_path / "report")
    assert status == 0, err
    _names_file_and_change(out + err, bag)
    assert label_path(bag).read_bytes() == before
    with (tmp_path / "report" / "predictions.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert any(r["truth"] == "leaf" for r in rows) and any(r["truth"] == "twig" for r in rows)


def _schema1_far(bag: Path) -> list[Segment]:
    """Replace the label file by a schema-1 one (no reading) whose three intervals lie where
    the wrong reading put them: past the end of the real audio."""
    doc = load_labels(label_path(bag), expected_fingerprint=None)
    assert doc is not None
    far = [Segment(20.0, 30.0, False, "ambient"), Segment(30.0, 45.0, True, "leaf"),
           Segment(45.0, 60.0, False, "ambient")]
    data = doc.replace(segments=tuple(far), history=()).to_dict()
    del data["reading"], data["review"]  # schema 1 had neither
    data["schema_version"] = 1
    label_path(bag).write_text(json.dumps(data))
    return far


def test_evaluate_with_no_labelled_window_fails_naming_the_cause(
        bag: Path, original: BagTruth, model: Path, tmp_path: Path) -> None:
    _schema1_far(bag)
    status, out, err = run("evaluate", bag, "--model", model, *RIGHT, "--no-viewer",
                           "--out", tmp_path / "report")
    assert status == 3, err  # a label file problem
    assert "Traceback" not in err
    decoded = original.n_audio_samples / 44100
    assert (f"{bag}: no window is labelled: its 3 intervals (from the label file "
            f"{label_path(bag)}) cover 0.0 s of the {decoded:.1f} s decoded audio") in err
    assert "records no reading" in err
    # It cannot be checked: said once, not per window or per stage.
    assert (out + err).count("records no reading of the audio") == 1
    assert "Table I" not in out and not (tmp_path / "report").exists()  # nothing scored


def test_evaluate_never_overwrites_recordings_or_reports_silently(
        bag: Path, model: Path, tmp_path: Path) -> None:
    saved, report = tmp_path / "saved", tmp_path / "report"
    argv = ["evaluate", bag, "--model", model, *RIGHT, "--save", saved, "--out", report]
    status, _, err = run(*argv)
    assert status == 0, err
    files = sorted(saved.glob("*.rrd")) + sorted(report.iterdir())
    assert {p.name for p in saved.glob("*.rrd")} == {"probe_leaf3.rrd", "evaluation.rrd"}
    stamps = {p: p.stat().st_mtime_ns for p in files}

    status, out, err = run(*argv)
    assert status == 2, err
    assert str(saved / "evaluation.rrd") in err and "--overwrite" in err
    assert "Traceback" not in err and "Table I" not in out  # refused before any work
    assert {p: p.stat().st_mtime_ns for p in files} == stamps  # nothing touched

    only_out = ["evaluate", bag, "--model", model, *RIGHT, "--no-viewer", "--out", report]
    status, _, err = run(*only_out)
    assert status == 2 and str(report / "predictions.csv") in err

    status, _, err = run(*argv, "--overwrite")
    assert status == 0, err
    assert "replacing" in err
    assert all(p.stat().st_mtime_ns != stamps[p] for p in files)

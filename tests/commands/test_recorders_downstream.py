"""The recorders' bags (``sounddevice_ros``, Foxglove ``RawAudio``, NAOqi ``AudioBuffer``),
written by the synthetic writer as each recorder writes them, ROS 1 and ROS 2 (mcap), through
the commands downstream of reading (issue 20 item 2): ``tune`` (its opening report and
label file name the recorder and what a stamp marks), ``annotate`` (its page's state names
the recorder), ``labels export`` to every format and ``import`` back, ``train`` and
``evaluate`` (windows labelled by the planted contacts, the report naming the bags). Each is
run as a user runs it, with no reading option: the recorder says rate, channels and coding.
``embed`` on such a bag: ``tests/model/test_embed_command.py``."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from annotate_harness import Annotate
from child_env import headless_env
from command_bags import CONTACTS, TOLERANCE_S, assert_planted

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.commands.labels_io import EXPORT_SUFFIXES
from contact_viewer.labels.formats import FORMATS
from contact_viewer.labels.store import label_path, load_labels
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

#: (recorder, ROS version, class) of each bag; ROS 2 bags are mcap folders.
CASES = [("sounddevice_ros", 1, "twig"), ("sounddevice_ros", 2, "leaf"),
         ("foxglove_raw_audio", 2, "trunk"), ("naoqi", 1, "leaf")]
SMALL: dict[str, Any] = {"width": 32, "height": 24, "fps": 10.0, "duration_s": 8.0,
                         "contacts": CONTACTS}


def _id(case: tuple[str, int, str]) -> str:
    return f"{case[0]}-ros{case[1]}"


def _write(folder: Path, recorder: str, ros_version: int, label: str, n: int = 1,
           seed: int = 1) -> BagTruth:
    name = f"probe_{label}{n}" + (".bag" if ros_version == 1 else "")
    spec = BagSpec.for_recorder(recorder, label=label, ros_version=ros_version, seed=seed,
                                **SMALL)
    return write_bag(folder / name, spec)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, BagTruth]:
    """One 8 s bag per case, contacts planted at CONTACTS, each in its own folder."""
    return {_id(c): _write(tmp_path_factory.mktemp(_id(c)), *c) for c in CASES}


def run(argv: list[Any]) -> tuple[int, str, str]:
    """``contact-viewer ARGV`` in this process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def reading_line(truth: BagTruth, recorder: str) -> str:
    """How the opening report names the audio's reading (``Reading.describe``)."""
    return (f"audio: {truth.spec.audio_format} {truth.sample_rate} Hz {truth.channels} ch from "
            f"{truth.audio_topic} ({recorder}), receive clock (stamp end)")


def contacts_of(doc: Any) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in doc.segments if s.contact]


@pytest.mark.parametrize("case", [CASES[0], CASES[2]], ids=_id)
def test_tune_names_the_recorder_and_its_label_file_keeps_it(
        case: tuple[str, int, str], bags: dict[str, BagTruth], tmp_path: Path) -> None:
    """``tune --save`` driven through stdin: the opening report names the reading, the
    label file records it, a split at the cursor lands in the file, the planted contacts
    stay."""
    recorder, _, label = case
    truth = bags[_id(case)]
    labels = tmp_path / "labels"
    mid = round(sum(CONTACTS[0]) / 2, 3)
    proc = subprocess.run(
        [sys.executable, "-m", "contact_viewer.cli", "tune", str(truth.path), "--save",
         str(tmp_path / "tune.rrd"), "--labels-dir", str(labels), "--user", "ana"],
        input=f"goto {mid}\nsplit\nquit\n", capture_output=True, text=True, timeout=180,
        env=headless_env(tmp_path / "xdg"), check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    said = proc.stdout + proc.stderr
    assert reading_line(truth, recorder) in said, said
    assert "Traceback" not in said and "warning" not in said, said

    doc = load_labels(label_path(truth.path, labels),
                      expected_fingerprint=fingerprint(truth.path).to_dict())
    assert doc is not None and doc.reading is not None
    reading = doc.reading
    assert (reading.recorder, reading.stamp, reading.clock, reading.sample_rate_hz,
            reading.channels) == (recorder, "end", "receive", truth.sample_rate, truth.channels)
    assert doc.label == label and [e.op for e in doc.history] == ["split"]
    first, second, third = [s for s in doc.segments if s.contact]
    assert (first.source, second.source, third.source) == ("manual", "manual", "auto")
    assert first.end_s == second.start_s == mid
    assert_planted([(first.start_s, second.end_s), (third.start_s, third.end_s)])


@pytest.fixture
def annotate_run(tmp_path: Path) -> Iterator[list[Annotate]]:
    """``annotate`` subprocesses started by a test; killed at the end if still running."""
    started: list[Annotate] = []
    yield started
    for one in started:
        if one.proc.poll() is None:
            one.proc.send_signal(signal.SIGKILL)
            one.proc.wait()


@pytest.mark.parametrize("case", [CASES[1], CASES[3]], ids=_id)
def test_annotate_page_names_the_recorder(case: tuple[str, int, str],
                                          bags: dict[str, BagTruth], tmp_path: Path,
                                          annotate_run: list[Annotate]) -> None:
    """``annotate --no-browser`` as a user starts it: its page's state holds the planted
    contacts and the reading (the recorder, what a stamp marks); an edit from the page
    lands in a label file that records the same reading."""
    recorder, _, label = case
    truth = bags[_id(case)]
    labels = tmp_path / "labels"
    page = Annotate([str(truth.path), "--labels-dir", str(labels), "--user", "ana"],
                    headless_env(tmp_path / "xdg"))
    annotate_run.append(page)
    page.wait_for(r"^ready: labels in", 120)
    assert any(reading_line(truth, recorder) in line for line in page.seen), page.seen
    state = page.wait_phase("ready")
    assert state["reading"]["recorder"] == recorder and state["reading"]["stamp"] == "end"
    assert state["label"] == label
    assert_planted([(s["start_s"], s["end_s"]) for s in state["intervals"] if s["contact"]])

    code, answer = page.api("action", {"op": "edit", "name": "split", "t": 3.0})
    assert code == 200 and answer["ok"], answer
    assert page.stop() == 143
    doc = load_labels(label_path(truth.path, labels), expected_fingerprint=None)
    assert doc is not None and doc.reading is not None
    assert doc.reading.to_dict() == state["reading"]
    assert [e.op for e in doc.history] == ["split"]
    assert any(s.end_s == 3.0 and s.source == "manual" for s in doc.segments)


@pytest.mark.parametrize("case", CASES, ids=_id)
def test_labels_export_to_every_format_and_import_back(
        case: tuple[str, int, str], bags: dict[str, BagTruth], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """``segment``, then ``labels export`` to each format: the planted contacts in the
    exported CSV; each export imported into a copy of the bag gives the same intervals."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    recorder, ros_version, label = case
    truth = bags[_id(case)]
    labels = tmp_path / "labels"
    assert run(["segment", truth.path, "--labels-dir", labels])[0] == 0
    original = load_labels(label_path(truth.path, labels), expected_fingerprint=None)
    assert original is not None and original.reading is not None
    assert original.reading.recorder == recorder
    assert_planted(contacts_of(original))

    out = tmp_path / "exported"
    for fmt in FORMATS:
        status, _, err = run(["labels", "export", truth.path, "--labels-dir", labels,
                              "--format", fmt, "--out", f"{out}/"])
        assert status == 0, err
    stem = truth.path.name.removesuffix(".bag")
    with (out / f"{stem}{EXPORT_SUFFIXES['csv']}").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert_planted([(float(r["onset"]), float(r["onset"]) + float(r["duration"]))
                    for r in rows if r["contact"] == "1"])
    assert {r["label"] for r in rows} == {label, AMBIENT}

    twin = tmp_path / "twin" / truth.path.name
    twin.parent.mkdir()
    (shutil.copytree if ros_version == 2 else shutil.copy)(truth.path, twin)
    key = [(s.start_s, s.end_s, s.contact, s.label) for s in original.segments]
    for fmt in FORMATS:
        into = tmp_path / f"into-{fmt}"
        exported = out / f"{stem}{EXPORT_SUFFIXES[fmt]}"
        status, _, err = run(["labels", "import", exported, "--bag", twin, "--labels-dir",
                              into])
        assert status == 0, (fmt, err)
        created = load_labels(label_path(twin, into),
                              expected_fingerprint=fingerprint(twin).to_dict())
        assert created is not None
        got = [(s.start_s, s.end_s, s.contact, s.label) for s in created.segments]
        assert got == key, fmt
        assert [e.op for e in created.history] == ["import"]

    # Tuned after the import, the file's intervals are kept (manual work) and the warning
    # says where they came from.
    status, stdout, err = run(["segment", twin, "--labels-dir", into])
    assert status == 0 and " kept" in stdout, err
    assert f"imported from {stem}{EXPORT_SUFFIXES[FORMATS[-1]]}" in err, err


@pytest.fixture(scope="module")
def sounddevice_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[BagTruth]]:
    """``sounddevice_ros`` bags, ROS 1 and ROS 2 (mcap): four to train on (one folder), two
    more to evaluate."""
    root = tmp_path_factory.mktemp("sounddevice")
    (root / "train").mkdir()
    (root / "held").mkdir()
    train_on = [_write(root / "train", "sounddevice_ros", v, label, n=n, seed=20 + n)
                for n, (v, label) in enumerate([(1, "leaf"), (2, "twig"), (1, "trunk"),
                                                (2, "leaf")], start=1)]
    held = [_write(root / "held", "sounddevice_ros", v, label, n=n, seed=40 + n)
            for n, (v, label) in enumerate([(1, "twig"), (2, "trunk")], start=5)]
    return {"train": train_on, "held": held}


def test_train_and_evaluate_on_sounddevice_ros_bags(
        sounddevice_bags: dict[str, list[BagTruth]], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    train_on, held = sounddevice_bags["train"], sounddevice_bags["held"]
    model = tmp_path / "model"
    status, stdout, err = run(["train", train_on[0].path.parent, "--kind", "features", "--out",
                               model, "--epochs", "5", "--val", "0", "--seed", "0"])
    assert status == 0, err
    assert "Table I: multiclass" in stdout
    training = json.loads((model / "training.json").read_text())
    entries = {e["bag"]: e for e in training["bags"]}
    assert set(entries) == {str(t.path) for t in train_on}
    for truth in train_on:
        entry = entries[str(truth.path)]
        assert entry["classes"] == sorted({truth.label, AMBIENT}), "the planted class"
        assert entry["truth_source"] == "segmentation"
        assert entry["fingerprint"] == fingerprint(truth.path).to_dict()

    report = tmp_path / "report"
    status, stdout, err = run(["evaluate", *(t.path for t in held), "--model", model,
                               "--no-viewer", "--out", report])
    assert status == 0, err
    assert "Traceback" not in err and "Per trial" in stdout
    doc = json.loads((report / "report.json").read_text())
    assert {t["trial"] for t in doc["trials"]} == {t.path.name for t in held}
    with (report / "predictions.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    for truth in held:
        mine = [r for r in rows if r["bag"] == truth.path.name]
        labelled = [r for r in mine if r["truth"] == truth.label]
        assert mine and labelled, "windows of the planted class"
        for r in labelled:  # majority rule: at least half the window in a planted contact
            start, end = float(r["t_start_s"]), float(r["t_end_s"])
            inside = max(min(end, b) - max(start, a) for a, b in CONTACTS)
            assert inside >= (end - start) / 2 - TOLERANCE_S, (start, end)
        assert {r["truth"] for r in mine} - {""} == {truth.label, AMBIENT}  # "": no class

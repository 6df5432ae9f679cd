"""``contact-viewer labels export|import``: round trips through every format, refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.labels.edits import EditSession
from contact_viewer.labels.formats import FORMATS
from contact_viewer.labels.store import backup_path, label_path, load_labels, save_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import analyze
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

SPEC: dict[str, Any] = {"width": 64, "height": 48, "fps": 10.0, "duration_s": 8.0,
                        "contacts": ((2.0, 4.0), (5.5, 7.0))}
SUFFIX = {"csv": ".csv", "tsv": ".tsv", "json": ".intervals.json", "audacity": ".txt",
          "textgrid": ".TextGrid"}


@pytest.fixture(autouse=True)
def _no_user_labels(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))


@pytest.fixture(scope="module")
def original(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("labels_cli") / "probe_twig2.bag",
                     BagSpec(label="twig", seed=5, **SPEC))


@pytest.fixture
def bag(tmp_path: Path, original: BagTruth) -> Path:
    """A fresh copy of the bag, with a hand-corrected label file beside it."""
    path = tmp_path / "src" / "probe_twig2.bag"
    path.parent.mkdir()
    shutil.copy(original.path, path)
    assert main(["segment", str(path)]) == 0
    doc = load_labels(label_path(path), expected_fingerprint=None)
    assert doc is not None
    session = EditSession(doc, user="tester")
    first_contact = next(s for s in doc.segments if s.contact)
    session.apply("split", t=first_contact.start_s + 0.7)
    save_labels(label_path(path), session.doc)
    return path


@pytest.fixture
def twin(tmp_path: Path, original: BagTruth) -> Path:
    """Another copy of the same recording, without a label file."""
    path = tmp_path / "dst" / "probe_twig2.bag"
    path.parent.mkdir()
    shutil.copy(original.path, path)
    return path


def _key(segments: tuple[Segment, ...]) -> list[tuple[float, float, bool, str]]:
    return [(s.start_s, s.end_s, s.contact, s.label) for s in segments]


@pytest.mark.parametrize("fmt", FORMATS)
def test_export_then_import_gives_the_same_intervals(
        fmt: str, bag: Path, twin: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    original = load_labels(label_path(bag), expected_fingerprint=None)
    # The planted contacts, the first split in two by hand.
    assert original is not None
    assert sum(s.contact for s in original.segments) == len(SPEC["contacts"]) + 1
    out = tmp_path / "exported"
    assert main(["labels", "export", str(bag), "--format", fmt, "--out", f"{out}/"]) == 0
    exported = out / f"probe_twig2{SUFFIX[fmt]}"
    assert exported.is_file()
    capsys.readouterr()

    assert main(["labels", "import", str(exported), "--bag", str(twin), "--format", fmt]) == 0
    created = load_labels(label_path(twin), expected_fingerprint=fingerprint(twin).to_dict())
    assert created is not None
    assert _key(created.segments) == _key(original.segments)
    assert {s.source for s in created.segments} == {"manual"}
    assert created.label == "twig" and created.bag_name == "probe_twig2.bag"
    assert [e.op for e in created.history] == ["import"]
    assert created.history[0].args["format"] == fmt
    assert created.history[0].args["intervals"] == len(original.segments)
    assert not backup_path(label_path(twin)).exists()

    # Importing again into the existing file appends to its history and keeps a .bak.
    before = label_path(twin).read_bytes()
    assert main(["labels", "import", str(exported), "--bag", str(twin)]) == 0  # by suffix
    again = load_labels(label_path(twin), expected_fingerprint=None)
    assert again is not None and [e.op for e in again.history] == ["import", "import"]
    assert _key(again.segments) == _key(original.segments)
    assert backup_path(label_path(twin)).read_bytes() == before

    # Imported intervals are manual work: segment keeps them.
    capsys.readouterr()
    assert main(["segment", str(twin)]) == 0
    assert " kept" in capsys.readouterr().out


def test_export_to_stdout_and_from_a_label_file(
        bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["labels", "export", str(bag), "--format", "csv"]) == 0
    from_bag = capsys.readouterr().out
    assert from_bag.splitlines()[0] == "onset,duration,label,contact,source"
    doc = load_labels(label_path(bag), expected_fingerprint=None)
    assert doc is not None
    assert len(from_bag.splitlines()) == 1 + len(doc.segments)  # a header, a row an interval
    assert sum(",1," in line for line in from_bag.splitlines()) == len(SPEC["contacts"]) + 1
    assert main(["labels", "export", str(label_path(bag)), "-f", "csv"]) == 0
    assert capsys.readouterr().out == from_bag


def test_export_a_bag_without_label_file_gives_the_automatic_intervals(
        twin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "auto.json"
    assert main(["labels", "export", str(twin), "--out", str(target)]) == 0  # format by suffix
    assert "automatic" in capsys.readouterr().err
    doc = json.loads(target.read_text())
    auto = analyze(read_bag(twin)).segments
    assert [(s["start_s"], s["end_s"], s["label"]) for s in doc["segments"]] == [
        (round(s.start_s, 6), round(s.end_s, 6), s.label) for s in auto]
    assert not label_path(twin).exists()  # exporting writes no label file


def test_textgrid_spans_the_bag(bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["labels", "export", str(bag), "--format", "textgrid"]) == 0
    text = capsys.readouterr().out
    xmax = float(text.splitlines()[4].split("=")[1])
    doc = load_labels(label_path(bag), expected_fingerprint=None)
    assert doc is not None
    # The bag's span, or the last interval's end when the last audio message runs past it.
    assert xmax == pytest.approx(max(SPEC["duration_s"], doc.segments[-1].end_s), abs=0.01)


@pytest.mark.parametrize("damage", ["garbage", "foreign"])
def test_import_refuses_a_bad_label_file(
        damage: str, bag: Path, twin: Path, tmp_path: Path, original: BagTruth,
        capsys: pytest.CaptureFixture[str]) -> None:
    exported = tmp_path / "x.csv"
    assert main(["labels", "export", str(bag), "--out", str(exported)]) == 0
    target = label_path(twin)
    if damage == "garbage":
        target.write_text("not json at all")
    else:
        other = write_bag(tmp_path / "other_leaf1.bag", BagSpec(label="leaf", seed=9, **SPEC))
        assert main(["segment", str(other.path)]) == 0
        shutil.copy(label_path(other.path), target)
    damaged = target.read_bytes()
    capsys.readouterr()
    assert main(["labels", "import", str(exported), "--bag", str(twin)]) == 3
    err = capsys.readouterr().err
    assert str(target) in err
    assert ("not valid JSON" if damage == "garbage" else "belongs to another bag") in err
    assert target.read_bytes() == damaged
    assert not backup_path(target).exists()


def test_import_reports_a_malformed_file_by_line(
        twin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("1.0\t2.0\ttwig\n3.0\tlater\ttwig\n")
    assert main(["labels", "import", str(bad), "--bag", str(twin)]) == 3
    err = capsys.readouterr().err
    assert "line 2" in err and str(bad) in err
    assert not label_path(twin).exists()


def test_export_needs_a_format_or_a_suffix(bag: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["labels", "export", str(bag)]) == 2
    assert "--format" in capsys.readouterr().err
    assert main(["labels", "export", str(bag), str(bag), "-f", "csv"]) == 2
    assert "--out DIR" in capsys.readouterr().err

"""``contact-viewer segment`` over folders: label files written, kept, replaced, refused."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest
from interrupted_batch import interrupt_segment

from contact_viewer.bag.discover import find_bags
from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.commands.segment_batch import segment_one
from contact_viewer.labels.edits import EditSession
from contact_viewer.labels.store import backup_path, label_path, load_labels, save_labels
from contact_viewer.session.summary_cache import CACHE_NAME
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

SMALL: dict[str, Any] = {"width": 64, "height": 48, "fps": 10.0, "duration_s": 8.0,
                         "contacts": ((2.0, 4.0), (5.5, 7.0))}
TOLERANCE_S = 0.05


@pytest.fixture(autouse=True)
def _no_user_labels(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep the user's default labels folder out of every test."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, BagTruth]:
    """Three bags written once: ROS 1 leaf, ROS 1 twig without force, ROS 2 trunk (jpeg)."""
    root = tmp_path_factory.mktemp("originals")
    return {
        "leaf": write_bag(root / "probe_leaf1.bag", BagSpec(label="leaf", seed=1, **SMALL)),
        "twig": write_bag(root / "probe_twig1.bag",
                          BagSpec(label="twig", seed=2, wrench=False, **SMALL)),
        "trunk": write_bag(root / "ros2_trunk1", BagSpec(label="trunk", seed=3, ros_version=2,
                                                         image_encoding="jpeg", **SMALL)),
    }


@pytest.fixture
def folder(tmp_path: Path, originals: dict[str, BagTruth]) -> Path:
    """A fresh copy: ``data/probe_leaf1.bag``, ``data/sub/probe_twig1.bag``,
    ``data/sub/deeper/ros2_trunk1/`` (a ROS 2 folder), plus clutter that is not a bag."""
    data = tmp_path / "data"
    (data / "sub" / "deeper").mkdir(parents=True)
    shutil.copy(originals["leaf"].path, data / "probe_leaf1.bag")
    shutil.copy(originals["twig"].path, data / "sub" / "probe_twig1.bag")
    shutil.copytree(originals["trunk"].path, data / "sub" / "deeper" / "ros2_trunk1")
    (data / "notes.txt").write_text("not a bag")
    (data / ".hidden").mkdir()
    shutil.copy(originals["leaf"].path, data / ".hidden" / "skipped_leaf1.bag")
    return data


def _bags(folder: Path) -> dict[str, Path]:
    return {"leaf": folder / "probe_leaf1.bag", "twig": folder / "sub" / "probe_twig1.bag",
            "trunk": folder / "sub" / "deeper" / "ros2_trunk1"}


def _run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _table(out: str) -> dict[str, list[str]]:
    """Rows of the summary table by bag path: [intervals, contact s, disagree s, warnings,
    status]."""
    rows = {}
    for line in out.splitlines()[1:]:
        cells = line.split()
        if len(cells) == 6:
            rows[cells[0]] = cells[1:]
    return rows


def _contacts(doc: Any) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in doc.segments if s.contact]


def _assert_planted(found: list[tuple[float, float]], tol_s: float = TOLERANCE_S) -> None:
    planted = SMALL["contacts"]
    assert len(found) == len(planted), found
    for (s, e), (ps, pe) in zip(found, planted, strict=True):
        assert abs(s - ps) <= tol_s and abs(e - pe) <= tol_s, found


def test_find_bags_searches_folders_recursively(folder: Path) -> None:
    bags, problems = find_bags([folder])
    assert bags == sorted(_bags(folder).values(), key=str)
    assert problems == []
    empty = folder / "empty"
    empty.mkdir()
    bags, problems = find_bags([empty, _bags(folder)["leaf"], _bags(folder)["leaf"]])
    assert bags == [_bags(folder)["leaf"]]  # each bag once
    assert len(problems) == 1 and "no bags found" in str(problems[0])


def test_batch_with_two_jobs_writes_then_rerun_is_unchanged(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, "segment", folder, "--jobs", "2")
    assert code == 0, err
    table = _table(out)
    bags = _bags(folder)
    assert set(table) == {str(p) for p in bags.values()}
    for name, bag in bags.items():
        row = table[str(bag)]
        assert row[-1] == "new"
        doc = load_labels(label_path(bag), expected_fingerprint=fingerprint(bag).to_dict())
        assert doc is not None and doc.label == name and doc.history == ()
        _assert_planted(_contacts(doc))
        assert int(row[0]) == len(doc.segments)
        assert float(row[1]) == pytest.approx(
            sum(s.duration_s for s in doc.segments if s.contact), abs=0.01)
    assert table[str(bags["twig"])][2] == "-"  # no force sensor in that bag
    assert float(table[str(bags["leaf"])][2]) >= 0.0
    assert "3 bags: 3 new" in out
    assert "[3/3]" in err  # plain progress lines: stderr is not a terminal here
    assert not (folder / ".hidden" / "skipped_leaf1.contact.json").exists()

    before = {n: label_path(b).read_bytes() for n, b in bags.items()}
    code, out, err = _run(capsys, "segment", folder, "--jobs", "2")
    assert code == 0, err
    assert {row[-1] for row in _table(out).values()} == {"unchanged"}
    assert {n: label_path(b).read_bytes() for n, b in bags.items()} == before
    assert not any(backup_path(label_path(b)).exists() for b in bags.values())


def test_changed_parameters_update_auto_only_files(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    leaf = _bags(folder)["leaf"]
    assert _run(capsys, "segment", leaf)[0] == 0
    first = label_path(leaf).read_bytes()
    code, out, _ = _run(capsys, "segment", leaf, "--preset", "tree_classifier")
    assert code == 0
    assert _table(out)[str(leaf)][-1] == "updated"
    doc = load_labels(label_path(leaf), expected_fingerprint=None)
    assert doc is not None and doc.preset == "tree_classifier" and doc.history == ()
    assert backup_path(label_path(leaf)).read_bytes() == first


def test_manual_edits_are_kept_unless_force(folder: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    bags = _bags(folder)
    leaf = bags["leaf"]
    assert _run(capsys, "segment", folder)[0] == 0
    doc = load_labels(label_path(leaf), expected_fingerprint=None)
    assert doc is not None
    session = EditSession(doc, user="tester")
    contact = next(s for s in doc.segments if s.contact)
    edited = session.apply("relabel", t=(contact.start_s + contact.end_s) / 2, label="twig")
    save_labels(label_path(leaf), edited)
    manual = label_path(leaf).read_bytes()

    code, out, err = _run(capsys, "segment", folder, "--jobs", "2")
    assert code == 0, err
    table = _table(out)
    assert table[str(leaf)][-1] == "kept"
    assert table[str(bags["twig"])][-1] == "unchanged"
    assert label_path(leaf).read_bytes() == manual

    # --json for that one bag reports the label file's intervals, not the analysis'.
    code, out, _ = _run(capsys, "segment", leaf, "--json")
    assert code == 0
    reported = json.loads(out)
    assert isinstance(reported, dict)
    assert {"label", "params", "segments"} <= set(reported)
    assert reported["status"] == "kept" and reported["intervals_from"] == "label_file"
    assert reported["segments"] == [
        {k: v for k, v in s.to_dict().items() if k != "source"} for s in edited.segments]
    assert any(s["label"] == "twig" for s in reported["segments"])

    code, out, err = _run(capsys, "segment", folder, "--force", "--jobs", "2")
    assert code == 0, err
    assert _table(out)[str(leaf)][-1] == "updated"
    assert backup_path(label_path(leaf)).read_bytes() == manual
    fresh = load_labels(label_path(leaf), expected_fingerprint=None)
    assert fresh is not None and fresh.history == ()
    assert {s.source for s in fresh.segments} == {"auto"}
    assert {s.label for s in fresh.segments if s.contact} == {"leaf"}
    assert fresh.created_at == doc.created_at


@pytest.mark.parametrize("damage", ["garbage", "foreign", "newer"])
def test_bad_label_file_is_reported_and_untouched(
        damage: str, folder: Path, originals: dict[str, BagTruth],
        capsys: pytest.CaptureFixture[str]) -> None:
    bags = _bags(folder)
    target = label_path(bags["twig"])
    if damage == "garbage":
        target.write_text('{"schema_version": 1, "bag_na')
    else:
        # A complete, valid label file, but of another bag or from a newer tool.
        assert _run(capsys, "segment", bags["leaf"])[0] == 0
        data = json.loads(label_path(bags["leaf"]).read_text())
        if damage == "newer":
            data["fingerprint"] = fingerprint(bags["twig"]).to_dict()
            data["schema_version"] = 99
        target.write_text(json.dumps(data))
    damaged = target.read_bytes()

    code, out, err = _run(capsys, "segment", folder, "--jobs", "2")
    assert code == 3  # LabelFileError's exit status
    table = _table(out)
    assert table[str(bags["twig"])] == ["-", "-", "-", "-", "error"]
    assert table[str(bags["trunk"])][-1] == "new"
    assert table[str(bags["leaf"])][-1] in ("new", "unchanged")
    assert target.read_bytes() == damaged
    assert not backup_path(target).exists()
    assert str(target) in err
    expected = {"garbage": "not valid JSON", "foreign": "belongs to another bag",
                "newer": "schema version 99"}[damage]
    assert expected in err


def test_json_for_several_bags_and_force_opinion(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bags = _bags(folder)
    code, out, _ = _run(capsys, "segment", folder, "--json", "--min-disagreement", "0")
    assert code == 0
    docs = {d["bag"]: d for d in json.loads(out)}
    assert set(docs) == {str(p) for p in bags.values()}
    assert docs[str(bags["twig"])]["force"] is None
    force = docs[str(bags["leaf"])]["force"]
    assert set(force) == {"threshold_n", "intervals", "disagreement_s", "disagreements"}
    assert force["threshold_n"] > 0
    # Force ramps up over 0.15 s, so it crosses its threshold a little inside the contact.
    _assert_planted([(a, b) for a, b in force["intervals"]], tol_s=0.1)
    # Audio and force agree up to their edges: disagreements are slivers at the edges.
    assert 0 < force["disagreement_s"] < 0.5
    assert force["disagreement_s"] == pytest.approx(
        sum(d["end_s"] - d["start_s"] for d in force["disagreements"]), abs=1e-5)
    assert {d["kind"] for d in force["disagreements"]} <= {"audio_only", "force_only"}

    # A threshold no force reaches: force sees no contact, all audio contact disagrees.
    code, out, _ = _run(capsys, "segment", bags["leaf"], "--json", "--force-threshold", "1000")
    doc = json.loads(out)
    contact_s = sum(s["end_s"] - s["start_s"] for s in doc["segments"] if s["contact"])
    assert doc["force"]["threshold_n"] == 1000 and doc["force"]["intervals"] == []
    assert doc["force"]["disagreement_s"] == pytest.approx(contact_s, abs=1e-5)
    assert {d["kind"] for d in doc["force"]["disagreements"]} == {"audio_only"}


def test_force_check_is_a_library_function(originals: dict[str, BagTruth]) -> None:
    from contact_viewer.session.analysis import analyze, force_check

    data = read_bag(originals["leaf"].path, ReadOptions())
    analysis = analyze(data)
    check = force_check(data, analysis.segments)
    assert check is not None and check.topic == "/ft_sensor"
    _assert_planted(list(check.intervals), tol_s=0.1)
    assert force_check(read_bag(originals["twig"].path), ()) is None


def test_no_write_writes_nothing(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "segment", folder, "--no-write")
    assert code == 0
    assert {row[-1] for row in _table(out).values()} == {"new"}
    assert "nothing written" in out
    assert not list(folder.rglob("*.contact.json"))


def test_label_file_shared_by_two_bags_is_refused(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    twin = tmp_path / "other" / "probe_leaf1.bag"  # same name, another folder
    twin.parent.mkdir()
    shutil.copy(_bags(folder)["leaf"], twin)
    labels = tmp_path / "labels"
    code, out, err = _run(capsys, "segment", _bags(folder)["leaf"], twin, "--labels-dir", labels)
    assert code == 3
    table = _table(out)
    assert table[str(_bags(folder)["leaf"])][-1] == "new"
    assert table[str(twin)][-1] == "error"
    assert "same name" in err
    # One label file; beside it only the dataset page's summary cache that segment keeps.
    assert sorted(p.name for p in labels.iterdir()) == [CACHE_NAME, "probe_leaf1.contact.json"]


def test_segment_one_result(folder: Path) -> None:
    from contact_viewer.session.analysis import AnalysisSettings

    leaf = _bags(folder)["leaf"]
    result = segment_one(leaf, AnalysisSettings(), write=False)
    assert result.status == "new" and not label_path(leaf).exists()
    assert result.label_file == label_path(leaf)
    assert result.force is not None and result.disagreement_s is not None
    assert result.contact_s == pytest.approx(3.5, abs=0.1)
    missing = segment_one(folder / "missing_leaf1.bag", AnalysisSettings())
    assert missing.status == "error" and missing.exit_code == 2
    assert "no such file" in (missing.error or "")


@pytest.mark.skipif(os.name != "posix", reason="sends SIGINT")
def test_ctrl_c_stops_workers_and_leaves_complete_files(tmp_path: Path) -> None:
    # 200 links of a 30 s bag: ~30 s of work remain at the signal (see interrupted_batch).
    source = write_bag(tmp_path / "probe_leaf1.bag",
                       BagSpec(label="leaf", seed=1, **{**SMALL, "duration_s": 30.0}))
    n = 200
    run = interrupt_segment(source.path, tmp_path / "many", n, "--jobs", "2", timeout_s=30)
    assert run.code == 130, run.log
    assert "interrupted" in run.log
    run.check_label_files(n)

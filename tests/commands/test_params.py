"""``commands.params``: one bag's parameters carried to the bags of its embodiment, on real
synthetic bags of both embodiments: the preview's counts, the label files written (manual
interval kept, provenance in the history), a held label file skipped, the Dask path, and
the command line's preview / --dry-run / --yes."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest
from command_bags import CONTACTS, probe_spec, robot_spec
from lock_holder import lock_held_elsewhere

from contact_viewer.cli import main
from contact_viewer.commands.executor import ExecutorSettings, start_local_cluster
from contact_viewer.commands.params import (
    APPLY_OP,
    ApplySettings,
    apply_params,
    interval_changes,
    preview_params,
)
from contact_viewer.commands.segment import segment_bags
from contact_viewer.errors import LabelFileError
from contact_viewer.labels.edits import add_interval, delete_at
from contact_viewer.labels.store import label_path, load_labels, save_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.synthetic import BagSpec, write_bag

#: The gap between the planted contacts is 1.5 s: squeezing gaps up to 2 s merges them.
MERGING = {"gamma_squeeze_s": 2.0}
MANUAL = (0.2, 0.8)


def _info(spec: BagSpec) -> BagSpec:
    """The bag says its audio format (AudioInfo), so one folder holds both embodiments."""
    return dataclasses.replace(spec, audio_info=True)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three probe bags and a robot bag, segmented; the source's parameters then changed."""
    root = tmp_path_factory.mktemp("dataset")
    write_bag(root / "probe_leaf1.bag", _info(probe_spec("leaf", seed=1)))
    write_bag(root / "probe_twig1.bag", _info(probe_spec("twig", seed=2)))
    write_bag(root / "robot_trunk1.bag", _info(robot_spec()))
    run = segment_bags([root])
    assert {r.status for r in run.results} == {"new"}
    write_bag(root / "probe_leaf2.bag", _info(probe_spec("leaf", seed=4)))  # no label file
    source = label_path(root / "probe_leaf1.bag")
    doc = load_labels(source, expected_fingerprint=None)
    assert doc is not None
    save_labels(source, doc.replace(params={**doc.params, **MERGING}, preset="paper+custom"))
    twig = label_path(root / "probe_twig1.bag")
    doc = load_labels(twig, expected_fingerprint=None)
    assert doc is not None
    save_labels(twig, doc.replace(segments=add_interval(delete_at(doc.segments, MANUAL[0]),
                                                                *MANUAL, "twig")))
    return root


@pytest.fixture
def dataset(folder: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "dataset"
    shutil.copytree(folder, copy)
    return copy


def _settings(**more: object) -> ApplySettings:
    return ApplySettings(user="tester", **more)  # type: ignore[arg-type]


def test_interval_changes_pairs_by_overlap() -> None:
    old = [Segment(2.0, 4.0, True, "leaf"), Segment(5.5, 7.0, True, "leaf")]
    new = [Segment(2.1, 7.0, True, "leaf"), Segment(8.0, 9.0, True, "leaf"),
           Segment(0.0, 2.0, False, "ambient")]
    assert interval_changes(old, new) == (1, 1, pytest.approx(3.0))
    assert interval_changes(old, old) == (0, 0, 0.0)


def test_preview_counts_and_apply_writes_keeping_manual_work(dataset: Path) -> None:
    source = dataset / "probe_leaf1.bag"
    before = {p: p.read_bytes() for p in dataset.glob("*.contact.json")}
    preview = preview_params(source, [dataset], _settings())
    assert {p.read_bytes() for p in dataset.glob("*.contact.json")} == set(before.values())
    assert preview.excluded == (dataset / "robot_trunk1.bag",)
    by_bag = {c.bag.name: c for c in preview.changes}
    assert set(by_bag) == {"probe_twig1.bag", "probe_leaf2.bag"}
    twig, new = by_bag["probe_twig1.bag"], by_bag["probe_leaf2.bag"]
    # The two planted contacts become one: one removed, its end moved by about 3 s.
    assert (twig.status, twig.added, twig.removed, twig.n_before, twig.n_after) == \
        ("change", 0, 1, 3, 2)  # the manual interval counts as contact before and after
    assert twig.moved_s == pytest.approx(CONTACTS[1][1] - CONTACTS[0][1], abs=0.1)
    assert twig.n_manual == 1
    assert (new.status, new.n_before, new.n_after) == ("new", 0, 1)
    assert preview.moved_s == twig.moved_s
    assert preview.summary().startswith(
        f"1 bag changes: +0 contact intervals, -1, boundaries moved by up to "
        f"{twig.moved_s:.3f} s; 1 new label file")
    assert "1 of another embodiment left out" in preview.summary()

    run = apply_params(preview)
    assert [c.written for c in run.changes] == [True, True]
    doc = load_labels(label_path(dataset / "probe_twig1.bag"), expected_fingerprint=None)
    assert doc is not None
    contacts = [(s.start_s, s.end_s, s.source) for s in doc.segments if s.contact]
    assert contacts[0] == (*MANUAL, "manual")
    assert len(contacts) == 2 and contacts[1][1] == pytest.approx(CONTACTS[1][1], abs=0.05)
    assert doc.params["gamma_squeeze_s"] == 2.0 and doc.preset == "paper+custom"
    assert doc.label == "twig"
    edit = doc.history[-1]
    assert edit.op == APPLY_OP and edit.user == "tester"
    assert edit.args["from_bag"] == str(source)
    assert edit.args["from_label_file"] == str(label_path(source))
    assert edit.args["params"]["gamma_squeeze_s"] == 2.0
    assert label_path(dataset / "probe_twig1.bag").with_suffix(".json.bak").exists()
    robot = label_path(dataset / "robot_trunk1.bag")
    assert robot.read_bytes() == before[robot]
    # Applying again changes nothing.
    again = preview_params(source, [dataset], _settings())
    assert [c.status for c in again.changes] == ["same", "same"]


def test_a_held_label_file_is_skipped_in_the_preview_and_at_the_write(dataset: Path) -> None:
    source = dataset / "probe_leaf1.bag"
    twig = label_path(dataset / "probe_twig1.bag")
    text = twig.read_bytes()
    with lock_held_elsewhere(twig, "annotate, page on port 8123") as pid:
        preview = preview_params(source, [dataset / "probe_twig1.bag"], _settings())
    [change] = preview.changes
    assert change.status == "skipped" and f"process {pid}" in (change.note or "")
    assert "annotate, page on port 8123" in (change.note or "")

    preview = preview_params(source, [dataset], _settings())
    with lock_held_elsewhere(twig) as pid:
        run = apply_params(preview)
    by_bag = {c.bag.name: c for c in run.changes}
    assert by_bag["probe_twig1.bag"].status == "skipped"
    assert f"process {pid}" in (by_bag["probe_twig1.bag"].note or "")
    assert by_bag["probe_leaf2.bag"].written
    assert twig.read_bytes() == text


def test_a_label_file_changed_after_the_preview_is_not_overwritten(dataset: Path) -> None:
    preview = preview_params(dataset / "probe_leaf1.bag", [dataset], _settings())
    twig = label_path(dataset / "probe_twig1.bag")
    doc = load_labels(twig, expected_fingerprint=None)
    assert doc is not None
    save_labels(twig, doc.replace(label="trunk"))
    text = twig.read_bytes()
    run = apply_params(preview, only=[dataset / "probe_twig1.bag"])
    by_bag = {c.bag.name: c for c in run.changes}
    assert by_bag["probe_twig1.bag"].status == "skipped"
    assert "changed since the preview" in (by_bag["probe_twig1.bag"].note or "")
    assert not by_bag["probe_leaf2.bag"].written  # not in ``only``
    assert twig.read_bytes() == text
    assert not label_path(dataset / "probe_leaf2.bag").exists()


def test_the_source_needs_a_label_file(dataset: Path) -> None:
    with pytest.raises(LabelFileError, match="has no label file"):
        preview_params(dataset / "probe_leaf2.bag", [dataset], _settings())


def test_the_dask_executor_gives_the_local_preview(dataset: Path) -> None:
    pytest.importorskip("distributed")
    local = preview_params(dataset / "probe_leaf1.bag", [dataset], _settings())
    cluster = start_local_cluster(2)
    try:
        dask = preview_params(dataset / "probe_leaf1.bag", [dataset], _settings(
            executor=ExecutorSettings(kind="dask", scheduler=cluster.scheduler_address)))
    finally:
        cluster.close()
    # a bag's error is a result with its message in ``note``: shown when the two differ
    errors = [c.note for c in (*dask.changes, *local.changes) if c.status == "error"]
    assert [(c.bag, c.status, c.added, c.removed, c.moved_s, c.after is not None and
             c.after.segments) for c in dask.changes] == \
        [(c.bag, c.status, c.added, c.removed, c.moved_s, c.after is not None and
          c.after.segments) for c in local.changes], errors


def test_the_command_line_previews_then_writes(dataset: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    args = ["labels", "apply-params", "--from", str(dataset / "probe_leaf1.bag"),
            str(dataset)]
    twig = label_path(dataset / "probe_twig1.bag")
    text = twig.read_bytes()
    assert main([*args, "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "probe_twig1.bag: +0 -1 contact intervals (3 -> 2)" in out
    assert "probe_leaf2.bag: new label file, 1 contact intervals" in out
    assert "1 bag changes: +0 contact intervals, -1" in out and "--dry-run" in out
    assert twig.read_bytes() == text
    assert main(args) == 2  # stdin is no terminal and no --yes
    assert "pass --yes" in capsys.readouterr().err
    assert main([*args, "--yes"]) == 0
    assert "1 bag changed" in capsys.readouterr().out
    assert twig.read_bytes() != text

"""``commands.train.train`` and ``commands.evaluate.evaluate`` as a notebook calls them: the
model directory and report they return, checked against the bags' planted classes and
contacts."""

from __future__ import annotations

from pathlib import Path

import pytest
from command_bags import CONTACTS, ROBOT_READ, probe_spec, robot_spec

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.train import TrainRun, TrainSettings, train
from contact_viewer.errors import ModelError, ParameterError
from contact_viewer.model.report import PREDICTIONS_FILE, REPORT_FILE
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.synthetic import BagTruth, write_bag

pytestmark = pytest.mark.usefixtures("isolated")
CLASSES3 = ("leaf", "twig", "trunk")


@pytest.fixture(scope="module")
def probe_bags(tmp_path_factory: pytest.TempPathFactory) -> list[BagTruth]:
    """Two probe bags per class."""
    root = tmp_path_factory.mktemp("probe")
    return [write_bag(root / f"probe_{label}{n}.bag", probe_spec(label, seed=10 * n + i))
            for n in (1, 2) for i, label in enumerate(CLASSES3)]


@pytest.fixture(scope="module")
def trained(probe_bags: list[BagTruth], tmp_path_factory: pytest.TempPathFactory
            ) -> TrainRun:
    out = tmp_path_factory.mktemp("model") / "features"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CONTACT_VIEWER_CACHE", str(tmp_path_factory.mktemp("cache")))
        return train([probe_bags[0].path.parent], TrainSettings(kind="features", out=out,
                                                                val=0.3, epochs=20, seed=0))


def test_train_returns_the_model_directory_and_records_every_bag(
        trained: TrainRun, probe_bags: list[BagTruth]) -> None:
    out = trained.out_dir
    for name in ("config.json", "model.safetensors", "metrics.json", "metrics.txt",
                 "training.json"):
        assert (out / name).is_file(), name
    assert (out / "metrics.txt").read_text().strip() == trained.text
    entries = {e["bag"]: e for e in trained.record["bags"]}
    assert set(entries) == {str(t.path) for t in probe_bags}
    for truth in probe_bags:
        entry = entries[str(truth.path)]
        assert entry["fingerprint"] == fingerprint(truth.path).to_dict()
        assert entry["classes"] == sorted({truth.label, AMBIENT}), "the planted class"
        assert entry["truth_source"] == "segmentation"
    sides = {e["split"] for e in entries.values()}
    assert sides == {"train", "val"}
    assert sorted(trained.result.train_bags + trained.result.val_bags) == sorted(
        e["bag_id"] for e in entries.values())


def test_evaluate_scores_the_robot_bags_windows_of_the_planted_contacts(
        trained: TrainRun, tmp_path: Path) -> None:
    robot = [write_bag(tmp_path / f"robot_{label}1.bag", robot_spec(label, seed=40 + i))
             for i, label in enumerate(CLASSES3)]
    settings = EvaluateSettings(model=trained.out_dir, session=BagSettings(read=ROBOT_READ),
                                out=tmp_path / "report", viewer=False)
    run = evaluate([t.path for t in robot], settings)
    assert run.exit_status == 0 and run.failures == [] and run.recordings == []
    assert {p.name for p in run.written} >= {PREDICTIONS_FILE, REPORT_FILE}
    report = run.report
    assert report is not None and report.seen_in_training == {}
    by_bag = {r.bag: r for r in report.results}
    for truth in robot:
        result = by_bag[truth.path]
        labelled = [i for i, t in enumerate(result.truth) if t == truth.label]
        assert labelled, "windows of the planted class"
        for i in labelled:  # majority rule: at least half of the window in a planted contact
            start, end = result.span_s(i)
            inside = max(min(end, b) - max(start, a) for a, b in CONTACTS)
            assert inside >= (end - start) / 2 - 0.05, (start, end)
    assert report.metrics.n == sum(t is not None for r in report.results for t in r.truth)


def test_a_training_bag_is_named_and_strict_refuses_it(
        trained: TrainRun, probe_bags: list[BagTruth]) -> None:
    seen = probe_bags[0].path
    progress = Progress()
    run = evaluate([seen], EvaluateSettings(model=trained.out_dir, viewer=False), progress)
    assert run.report is not None
    side = {e["bag"]: e["split"] for e in trained.record["bags"]}[str(seen)]
    assert run.report.seen_in_training == {str(seen): side}
    assert any("trained on this bag" in m and str(seen) in m for m in progress.messages)
    with pytest.raises(ModelError, match="--strict"):
        evaluate([seen], EvaluateSettings(model=trained.out_dir, viewer=False, strict=True))


def test_settings_are_checked_when_made(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r"--val 1\.5"):
        TrainSettings(kind="features", out=tmp_path, val=1.5)
    with pytest.raises(ParameterError, match="--stride 0"):
        EvaluateSettings(model=tmp_path, stride_s=0)

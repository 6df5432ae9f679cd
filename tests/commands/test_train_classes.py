"""``train`` and the classes it sees: a class with no labelled window is an error unless
``--allow-missing-class``; fewer than ``MIN_CLASS_WINDOWS`` training windows is a warning;
both are in ``training.json`` and come back as notes of ``evaluate``'s report."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from command_bags import probe_spec

from contact_viewer.cli import main
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.errors import ModelError
from contact_viewer.model.class_counts import MIN_CLASS_WINDOWS
from contact_viewer.model.record import TRAINING_FILE
from contact_viewer.synthetic import write_bag

pytestmark = pytest.mark.usefixtures("isolated")


@pytest.fixture(scope="module")
def no_trunk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("no_trunk")
    for i, label in enumerate(("leaf", "twig")):
        write_bag(root / f"probe_{label}1.bag", probe_spec(label, seed=i + 1))
    return root


def test_a_class_without_a_window_is_an_error(no_trunk: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ModelError, match=r"no labelled trunk window in the 2 bags .*"
                                         r"--allow-missing-class"):
        train([no_trunk], TrainSettings(kind="features", out=tmp_path / "m", val=0, epochs=2))
    assert not (tmp_path / "m").exists()
    status = main(["train", str(no_trunk), "--kind", "features", "--out",
                   str(tmp_path / "m2"), "--val", "0", "--epochs", "2"])
    err = capsys.readouterr().err
    assert status == ModelError.exit_code and "no labelled trunk window" in err
    assert "Traceback" not in err


def test_forced_and_thin_classes_are_warnings_in_training_json_and_evaluate(
        no_trunk: Path, tmp_path: Path) -> None:
    bags = tmp_path / "bags"
    bags.mkdir()
    for bag in no_trunk.glob("*.bag"):
        (bags / bag.name).symlink_to(bag)
    # One short trunk touch: 1.4 s, a few 0.8 s windows every 0.4 s.
    write_bag(bags / "probe_trunk1.bag",
              dataclasses.replace(probe_spec("trunk", seed=7), contacts=((2.0, 3.4),)))
    run = train([bags], TrainSettings(kind="features", out=tmp_path / "m", val=0, epochs=2,
                                      allow_missing_class=True))
    record = json.loads((tmp_path / "m" / TRAINING_FILE).read_text())
    counts = record["class_windows"]["train"]
    assert 0 < counts["trunk"] < min(MIN_CLASS_WINDOWS, counts["leaf"], counts["twig"])
    assert record["class_windows"]["minimum"] == MIN_CLASS_WINDOWS
    [warning] = [w for w in record["class_warnings"] if "trunk" in w]
    assert warning.startswith(f"only {counts['trunk']} trunk windows in training (fewer than "
                              f"{MIN_CLASS_WINDOWS})")
    assert f"warning: {warning}" in run.text
    report = evaluate([bags / "probe_leaf1.bag"], EvaluateSettings(
        model=tmp_path / "m", viewer=False, out=tmp_path / "report")).report
    assert report is not None and f"training: {warning}" in report.notes
    doc = json.loads((tmp_path / "report" / "report.json").read_text())
    assert f"training: {warning}" in doc["notes"]

    # Forced without a single trunk window: trained, and said so.
    forced = train([no_trunk], TrainSettings(kind="features", out=tmp_path / "f", val=0,
                                             epochs=2, allow_missing_class=True))
    assert any(w.startswith("no trunk window in training") for w in
               forced.record["class_warnings"])

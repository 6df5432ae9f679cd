"""``train`` with the paper's augmentation on recorder-style bags: copies of the training
bags only, the robot noise WAV of the config's embodiment or the command line, the record in
``training.json``; a bad noise WAV stops the command line in one line naming it."""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
from pathlib import Path

import pytest
from command_bags import probe_spec

from contact_viewer.cli import main
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.model.augment import AugmentSettings
from contact_viewer.synthetic import BagTruth, write_bag
from contact_viewer.synthetic.demo import write_noise_references

pytestmark = pytest.mark.usefixtures("isolated")


@pytest.fixture(scope="module")
def probe_bags(tmp_path_factory: pytest.TempPathFactory) -> list[BagTruth]:
    root = tmp_path_factory.mktemp("probe")
    return [write_bag(root / f"probe_{label}{n}.bag", probe_spec(label, seed=20 * n + i))
            for n in (1, 2) for i, label in enumerate(("leaf", "twig", "trunk"))]


@pytest.fixture(scope="module")
def robot_noise(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The robot's noise recorded without contact (the demo's ``robo_humming.wav``)."""
    folder = tmp_path_factory.mktemp("refs")
    write_noise_references(folder, seed=5, duration_s=2.0)
    return folder / "robo_humming.wav"


def blake2b(path: Path) -> str:
    return hashlib.blake2b(path.read_bytes(), digest_size=16).hexdigest()


def test_training_json_records_the_augmentation_and_only_training_bags_get_copies(
        probe_bags: list[BagTruth], robot_noise: Path, tmp_path: Path) -> None:
    folder = probe_bags[0].path.parent
    plain = train([folder], TrainSettings(kind="features", out=tmp_path / "plain", val=0.3,
                                          epochs=3, seed=1))
    assert plain.record["augment"] is None
    run = train([folder], TrainSettings(kind="features", out=tmp_path / "aug", val=0.3,
                                        epochs=3, seed=1, augment_seed=9,
                                        augment=AugmentSettings(copies=2, noise=(robot_noise,))))
    aug = run.record["augment"]
    assert aug["seed"] == 9
    assert aug["settings"]["copies"] == 2 and aug["settings"]["noise_snr_db"] == [30, 20, 10]
    assert sorted(aug["noise_by_bag"]) == sorted(run.result.train_bags)
    for noise in aug["noise_by_bag"].values():
        assert noise == [{"path": str(robot_noise), "blake2b": blake2b(robot_noise)}]
    on_disk = json.loads((tmp_path / "aug" / "training.json").read_text())
    assert on_disk["augment"] == aug and on_disk["interrupted"] is False
    train_n = run.result.metrics["train"].n
    assert train_n == 3 * plain.result.metrics["train"].n, "each training window + 2 copies"
    assert run.result.metrics["val"].n == plain.result.metrics["val"].n, "validation as it is"
    assert run.result.val_bags == plain.result.val_bags


def test_the_config_gives_each_embodiment_its_noise(
        probe_bags: list[BagTruth], robot_noise: Path, tmp_path: Path) -> None:
    settings = TrainSettings(kind="features", out=tmp_path / "m", augment=AugmentSettings(),
                             augment_noise={"probe": (robot_noise,), "robot": ()})
    assert settings.augment_for(probe_bags[0].path).noise == (robot_noise,)
    assert settings.augment_for(tmp_path / "tree1_robot_leaf.bag").noise == ()
    given = TrainSettings(kind="features", out=tmp_path / "m",
                          augment=AugmentSettings(noise=(tmp_path / "arm.wav",)),
                          augment_noise={"probe": (robot_noise,)})
    assert given.augment_for(probe_bags[0].path).noise == (tmp_path / "arm.wav",)
    assert TrainSettings(kind="features", out=tmp_path).augment_for(probe_bags[0].path) is None


def test_cli_augment_noise_trains_and_a_bad_wav_is_one_line(
        probe_bags: list[BagTruth], robot_noise: Path, tmp_path: Path) -> None:
    def run(*argv: object) -> tuple[int, str, str]:
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main([str(a) for a in argv])
        return status, out.getvalue(), err.getvalue()

    folder = probe_bags[0].path.parent
    status, out, _ = run("train", folder, "--kind", "features", "--out", tmp_path / "m",
                         "--epochs", "2", "--augment-noise", robot_noise, "--augment-copies",
                         "1")
    assert status == 0, out
    record = json.loads((tmp_path / "m" / "training.json").read_text())
    assert record["augment"]["settings"]["copies"] == 1
    assert record["augment"]["seed"] == 0, "--seed's"
    bad = tmp_path / "motor.wav"
    bad.write_text("not a wav")
    status, out, err = run("train", folder, "--kind", "features", "--out", tmp_path / "n",
                           "--augment-noise", bad)
    assert status == 2
    assert err.count("\n") == 1 and str(bad) in err and "Traceback" not in err
    assert not (tmp_path / "n").exists(), "stopped before any work"


class CtrlCAtEpoch(Progress):
    """The console's reporter, with Ctrl-C pressed while epoch ``at`` is being reported."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at
        self.lines_seen: list[str] = []

    def advance(self, name: str | None = None, status: str | None = None) -> None:
        super().advance(name, status)
        if name and name.startswith("epoch "):
            self.lines_seen.append(name)
            if name.startswith(f"epoch {self.at}:"):
                raise KeyboardInterrupt


def test_ctrl_c_during_the_epochs_saves_the_best_epoch_and_says_so(
        probe_bags: list[BagTruth], tmp_path: Path) -> None:
    from contact_viewer.model import load_model

    progress = CtrlCAtEpoch(3)
    run = train([probe_bags[0].path.parent], TrainSettings(kind="features", out=tmp_path / "m",
                                                           val=0.3, epochs=40), progress)
    assert run.exit_status == 130 and run.result.interrupted
    assert [line.split(":")[0] for line in progress.lines_seen] == ["epoch 1", "epoch 2",
                                                                   "epoch 3"]
    assert all(re.fullmatch(r"epoch \d+: loss \d\.\d{3} val \d\.\d{3} F1 [01]\.\d{3}", line)
               for line in progress.lines_seen), progress.lines_seen
    assert json.loads((tmp_path / "m" / "training.json").read_text())["interrupted"] is True
    assert any("stopped by Ctrl-C after epoch 3" in m for m in progress.messages)
    assert load_model(tmp_path / "m").config.kind == "features", "a complete model directory"

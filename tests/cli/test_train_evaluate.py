"""``contact-viewer train`` and ``contact-viewer evaluate`` on small generated probe / robot bags."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.segments.classes import CLASSES
from contact_viewer.synthetic import BagSpec, write_bag, write_demo_bags

ROBOT_AUDIO = ["--audio-rate", "44100", "--audio-channels", "2", "--audio-format", "F32LE"]
COLUMNS = ["bag", "t_start_s", "t_end_s", "truth", "prediction", "confidence",
           "p_leaf", "p_twig", "p_trunk", "p_ambient"]


def run(argv: list[Any]) -> tuple[int, str, str]:
    """``contact-viewer ARGV`` in this process: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module", autouse=True)
def private_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CONTACT_VIEWER_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Six 8 s probe bags (two per class) and two robot bags, in two folders."""
    root = tmp_path_factory.mktemp("bags")
    write_demo_bags(root / "probe", probe=6, duration_s=8.0, width=96, height=72)
    write_demo_bags(root / "robot", robot=2, probe=0, seed=10, duration_s=8.0, width=96,
                    height=72)
    return {"probe": root / "probe", "robot": root / "robot"}


@pytest.fixture(scope="module")
def trained(bags: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("model") / "features"
    status, stdout, stderr = run(["train", bags["probe"], "--kind", "features", "--out", out,
                                  "--epochs", "60", "--val", "0.5", "--seed", "0"])
    assert status == 0, stderr
    return out, stdout


def test_train_writes_the_model_and_validation_tables(trained: tuple[Path, str]) -> None:
    out, stdout = trained
    for name in ("config.json", "model.safetensors", "metrics.json", "metrics.txt",
                 "training.json"):
        assert (out / name).is_file(), name
    assert "Table I: multiclass" in stdout and "Table II: binary" in stdout
    assert "== val (" in stdout and "Per class" in stdout
    assert (out / "metrics.txt").read_text().strip() in stdout
    training = json.loads((out / "training.json").read_text())
    assert len(training["bags"]) == 6 and {b["truth_source"] for b in training["bags"]} == {
        "segmentation"}
    assert len(training["val_bags"]) == 3 and not set(training["val_bags"]) & set(
        training["train_bags"]), "validation is split by specimen"
    assert training["window_rule"] == "majority" and training["group"] == "specimen"
    # Each bag's fingerprint, as evaluate compares it.
    for entry in training["bags"]:
        assert entry["fingerprint"] == fingerprint(Path(entry["bag"])).to_dict()
        assert entry["split"] == ("val" if entry["bag_id"] in training["val_bags"] else "train")
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["metrics"]) == {"train", "val"}


def test_evaluate_writes_predictions_and_report(trained: tuple[Path, str], bags: dict[str, Path],
                                                tmp_path: Path) -> None:
    model, _ = trained
    report = tmp_path / "report"
    status, stdout, stderr = run(["evaluate", bags["robot"], "--model", model, *ROBOT_AUDIO,
                                  "--no-viewer", "--out", report])
    assert status == 0, stderr
    assert "Traceback" not in stderr and "\r" not in stderr, "no progress bar off a terminal"
    for title in ("Table I", "Table II", "Per class", "Confusion matrix", "Per trial"):
        assert title in stdout
    with (report / "predictions.csv").open() as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == COLUMNS
        rows = list(reader)
    doc = json.loads((report / "report.json").read_text())
    assert {"model", "classes", "tables", "metrics", "per_trial", "trials_by_errors",
            "most_confident_errors", "trials", "failed", "n_windows"} <= set(doc)
    assert doc["n_windows"] == len(rows) == sum(t["windows"] for t in doc["trials"])
    assert {r["bag"] for r in rows} == {t["trial"] for t in doc["trials"]} and len(doc["trials"]) == 2
    assert doc["per_trial"][-1]["trial"] == "ALL"
    assert doc["metrics"]["classes"] == list(CLASSES)
    for key in ("f1", "precision", "recall"):
        assert 0 <= doc["tables"]["multiclass"][key] <= 1 and 0 <= doc["tables"]["binary"][key] <= 1
    # The file's contract (not a test of the model: the model's predictions are checked
    # against an independent torch forward pass in tests/model/test_features_model.py, its
    # accuracy on held-out robot bags in tests/model, and report.json against scikit-learn
    # in test_report_equals_scikit_learn_on_predictions_csv): probabilities per row, the
    # prediction and its confidence read off them.
    for r in rows:
        p = np.array([float(r[f"p_{c}"]) for c in CLASSES])
        assert abs(p.sum() - 1) < 1e-4 and CLASSES[int(p.argmax())] == r["prediction"]
        assert float(r["confidence"]) == pytest.approx(p.max(), abs=1e-6)
        assert r["truth"] in (*CLASSES, "")
        assert float(r["t_end_s"]) - float(r["t_start_s"]) == pytest.approx(0.8, abs=1e-5)
    truth = [r["truth"] for r in rows if r["truth"]]
    pred = [r["prediction"] for r in rows if r["truth"]]
    confusion = np.array(doc["metrics"]["confusion"])
    assert confusion.sum() == len(truth)
    assert doc["metrics"]["accuracy"] == pytest.approx(np.mean(np.array(truth) == np.array(pred)))
    assert doc["window_rule"] == "majority"
    assert doc["training"]["window_rule"] == "majority"
    assert all(t["seen_in_training"] is None for t in doc["trials"])
    assert "trained on this bag" not in stderr
    # Probe -> robot transfer works on these bags (the demo's figure is measured on bigger ones).
    assert doc["metrics"]["binary"]["f1"] > 0.8
    for name in ("report.md", "confusion.png", "confusion_binary.png"):
        assert (report / name).stat().st_size > 0


def test_evaluate_saves_one_recording_per_trial_and_a_summary(
        trained: tuple[Path, str], bags: dict[str, Path], tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from blueprints import paths
    from contact_viewer.viewer.predictions import SUMMARY_CONFUSION, SUMMARY_REPORT

    model, _ = trained
    robot = sorted(bags["robot"].glob("*.bag"))
    out = tmp_path / "rrd"
    status, _stdout, stderr = run(["evaluate", *robot, "--model", model, *ROBOT_AUDIO, "--save",
                                  out])
    assert status == 0, stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([*(p.name.removesuffix(".bag") + ".rrd" for p in robot),
                            "evaluation.rrd"])
    summary = set(RrdReader(out / "evaluation.rrd").stream().collect().schema().entity_paths())
    assert {SUMMARY_CONFUSION, SUMMARY_REPORT} <= summary
    trial = set(RrdReader(out / names[0]).stream().collect().schema().entity_paths())
    assert {paths.MODEL_PREDICTION, paths.model_probability("leaf"), paths.SEGMENTS_AUTO,
            paths.AUDIO_WAVEFORM} <= trial
    # Several recordings need a folder, not one .rrd file.
    status, _, stderr = run(["evaluate", *robot, "--model", model, "--save", tmp_path / "x.rrd"])
    assert status == 2 and "give a folder" in stderr


def _incomplete(model: Path, tmp: Path) -> Path:
    d = tmp / "incomplete"
    d.mkdir()
    shutil.copy(model / "config.json", d)
    return d


def _other_classes(model: Path, tmp: Path) -> Path:
    d = tmp / "three"
    shutil.copytree(model, d)
    cfg = json.loads((d / "config.json").read_text())
    cfg["classes"] = ["leaf", "twig", "trunk"]
    (d / "config.json").write_text(json.dumps(cfg))
    return d


@pytest.mark.parametrize(("case", "message"), [
    ("missing", "model directory not found"),
    ("incomplete", "model.safetensors is missing"),
    ("classes", "model predicts classes"),
    ("window", "trained on 0.8 s windows, not the 1 s"),
])
def test_model_directory_errors_come_first_exit_4(
        case: str, message: str, trained: tuple[Path, str], tmp_path: Path) -> None:
    model, _ = trained
    target = {"missing": lambda: tmp_path / "no_model",
              "incomplete": lambda: _incomplete(model, tmp_path),
              "classes": lambda: _other_classes(model, tmp_path),
              "window": lambda: model}[case]()
    extra = ["--window", "1.0"] if case == "window" else []
    # The bag does not exist either: the model is checked before any bag is looked at.
    status, stdout, stderr = run(["evaluate", tmp_path / "no_such.bag", "--model", target,
                                  "--no-viewer", *extra])
    assert status == 4, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("contact-viewer: error: ")
    assert message in lines[0] and "Traceback" not in stderr and stdout == ""


def test_view_with_a_bad_model_fails_before_reading(trained: tuple[Path, str],
                                                   bags: dict[str, Path], tmp_path: Path) -> None:
    bag = sorted(bags["probe"].glob("*.bag"))[0]
    status, stdout, stderr = run([bag, "--model", tmp_path / "nope", "--save", tmp_path / "x.rrd"])
    assert status == 4 and "model directory not found" in stderr and stdout == ""
    assert not (tmp_path / "x.rrd").exists()


def test_train_option_errors(bags: dict[str, Path], tmp_path: Path) -> None:
    status, _, stderr = run(["train", bags["probe"], "--kind", "features", "--out",
                             tmp_path / "m", "--ast", tmp_path])
    assert status == 4 and "fusion encoders" in stderr and "Traceback" not in stderr
    status, _, stderr = run(["train", tmp_path / "empty_dir_missing", "--kind", "features",
                             "--out", tmp_path / "m"])
    assert status == 2 and "Traceback" not in stderr
    assert not (tmp_path / "m").exists()


def test_report_equals_scikit_learn_on_predictions_csv(trained: tuple[Path, str],
                                                      bags: dict[str, Path],
                                                      tmp_path: Path) -> None:
    """report.json's per-class, macro and weighted figures are sklearn's classification_report
    of predictions.csv (its labelled rows), and the binary ones sklearn's with contact
    positive; the printed tables show them."""
    from sklearn.metrics import classification_report

    model, _ = trained
    report = tmp_path / "report"
    status, stdout, stderr = run(["evaluate", bags["robot"], "--model", model, *ROBOT_AUDIO,
                                  "--no-viewer", "--out", report])
    assert status == 0, stderr
    with (report / "predictions.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["truth"]]
    truth = [r["truth"] for r in rows]
    pred = [r["prediction"] for r in rows]
    ref = classification_report(truth, pred, output_dict=True, zero_division=0)
    doc = json.loads((report / "report.json").read_text())
    m = doc["metrics"]
    listed = [c for c in ref if c in CLASSES]
    assert sorted(listed) == sorted(m["averages_over"])
    assert sorted(doc["tables"]["multiclass"]["averaged_classes"]) == sorted(listed)
    for c in listed:
        for ours, theirs in (("precision", "precision"), ("recall", "recall"),
                             ("f1", "f1-score"), ("support", "support")):
            assert abs(m["per_class"][c][ours] - ref[c][theirs]) <= 1e-9, (c, ours)
    for ours, theirs in (("macro_avg", "macro avg"), ("weighted_avg", "weighted avg")):
        for key, their_key in (("precision", "precision"), ("recall", "recall"),
                               ("f1", "f1-score"), ("support", "support")):
            assert abs(m[ours][key] - ref[theirs][their_key]) <= 1e-9, (ours, key)
    assert abs(m["accuracy"] - ref["accuracy"]) <= 1e-9
    table = doc["tables"]["multiclass"]
    assert abs(table["f1"] - ref["macro avg"]["f1-score"]) <= 1e-9
    assert abs(table["weighted_f1"] - ref["weighted avg"]["f1-score"]) <= 1e-9
    binary = [("contact" if v != "ambient" else "no_contact") for v in truth]
    binary_pred = [("contact" if v != "ambient" else "no_contact") for v in pred]
    bref = classification_report(binary, binary_pred, labels=["contact", "no_contact"],
                                 output_dict=True, zero_division=0)["contact"]
    for key, their_key in (("precision", "precision"), ("recall", "recall"),
                           ("f1", "f1-score"), ("support", "support")):
        assert abs(doc["tables"]["binary"][key] - bref[their_key]) <= 1e-9, key
    # The printed tables say what the averages run over and hold sklearn's rows.
    assert "scikit-learn's default" in stdout and "positive class" in stdout
    weighted = next(line for line in stdout.splitlines() if line.startswith("weighted avg"))
    assert weighted.split()[-2] == f"{ref['weighted avg']['f1-score']:.2f}"


def test_inside_rule_scores_only_whole_windows(trained: tuple[Path, str], bags: dict[str, Path],
                                               tmp_path: Path) -> None:
    model, _ = trained
    labelled = {}
    for rule in ("majority", "inside"):
        out = tmp_path / rule
        status, _, stderr = run(["evaluate", bags["robot"], "--model", model, *ROBOT_AUDIO,
                                 "--no-viewer", "--out", out, "--window-rule", rule])
        assert status == 0, stderr
        assert json.loads((out / "report.json").read_text())["window_rule"] == rule
        with (out / "predictions.csv").open() as f:
            rows = list(csv.DictReader(f))
        labelled[rule] = {(r["bag"], r["t_start_s"]): r["truth"] for r in rows if r["truth"]}
    # The same windows are predicted; inside labels a strict subset, with the same classes.
    assert set(labelled["inside"]) < set(labelled["majority"])
    assert all(labelled["majority"][k] == v for k, v in labelled["inside"].items())


def test_evaluate_names_a_training_bag_and_strict_refuses(
        trained: tuple[Path, str], bags: dict[str, Path], tmp_path: Path) -> None:
    model, _ = trained
    training = json.loads((model / "training.json").read_text())
    seen = Path(training["bags"][0]["bag"])
    side = training["bags"][0]["split"]
    robot = sorted(bags["robot"].glob("*.bag"))[0]
    out = tmp_path / "report"
    # (The robot bag has no AudioInfo: ROBOT_AUDIO; the probe bag's AudioInfo wins for it.)
    status, stdout, stderr = run(["evaluate", seen, robot, "--model", model, *ROBOT_AUDIO,
                                  "--no-viewer", "--out", out])
    assert status == 0, stderr
    warnings = [line for line in stderr.splitlines() if "trained on this bag" in line]
    assert len(warnings) == 1 and str(seen) in warnings[0] and side in warnings[0]
    assert str(robot) not in warnings[0]
    doc = json.loads((out / "report.json").read_text())
    marks = {t["bag"]: t["seen_in_training"] for t in doc["trials"]}
    assert marks == {str(seen): side, str(robot): None}
    assert f"seen in training: {seen}" in stdout

    # A copy of the bag under another name is the same recording: still caught.
    copy = tmp_path / "renamed_copy.bag"
    shutil.copy(seen, copy)
    status, stdout, stderr = run(["evaluate", copy, robot, "--model", model, *ROBOT_AUDIO,
                                  "--no-viewer", "--strict", "--out", tmp_path / "strict"])
    assert status == 4 and "Traceback" not in stderr
    errors = [line for line in stderr.splitlines() if line.startswith("contact-viewer: error:")]
    assert len(errors) == 1 and str(copy) in errors[0] and "--strict" in errors[0]
    assert stdout == "" and not (tmp_path / "strict").exists()
    # Bags it never saw pass --strict.
    status, _, stderr = run(["evaluate", robot, "--model", model, *ROBOT_AUDIO, "--no-viewer",
                             "--strict"])
    assert status == 0, stderr


SPECIMENS = ("tree1_leaf_split_1.bag", "tree1_leaf_split_2.bag", "tree2_leaf.bag",
             "tree3_twig_split_1.bag", "tree3_twig_split_2.bag", "tree4_twig.bag")


@pytest.fixture(scope="module")
def specimen_bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Robot-like bags (no AudioInfo, 4096-sample buffers received at their ends): two
    specimens recorded as two _split_N chunks each, two recorded whole."""
    root = tmp_path_factory.mktemp("specimens")
    for i, name in enumerate(SPECIMENS):
        label = "leaf" if "leaf" in name else "twig"
        write_bag(root / name, BagSpec(label=label, duration_s=6.0, contacts=((1.5, 3.5),),
                                       seed=40 + i, audio_info=False, samples_per_message=4096,
                                       width=32, height=24, wrench=False))
    return root


def test_train_never_splits_a_specimen(specimen_bags: Path, tmp_path: Path) -> None:
    from model_pass import prepare_bag

    from contact_viewer.model.bagpass import training_examples
    from contact_viewer.model.train import split_bags

    # The command: the chunks of one specimen are on one side, recorded as one group.
    out = tmp_path / "model"
    status, stdout, stderr = run(["train", specimen_bags, "--kind", "features", "--out", out,
                                  "--epochs", "2", "--val", "0.5", "--allow-missing-class"])
    assert status == 0, stderr
    training = json.loads((out / "training.json").read_text())
    side = {e["bag_id"]: e["split"] for e in training["bags"]}
    group = {e["bag_id"]: e["group"] for e in training["bags"]}
    assert group["tree1_leaf_split_1.bag"] == group["tree1_leaf_split_2.bag"] == "tree1_leaf"
    assert side["tree1_leaf_split_1.bag"] == side["tree1_leaf_split_2.bag"]
    assert side["tree3_twig_split_1.bag"] == side["tree3_twig_split_2.bag"]
    assert {side[n] for n in SPECIMENS} == {"train", "val"}
    assert "specimens" in stdout

    # The library's split over many seeds, on the same bags as the command read them.
    examples = [training_examples(prepare_bag(specimen_bags / n, window_s=0.8, stride_s=0.4), n)
                for n in SPECIMENS]
    apart_by_bag = 0
    for seed in range(20):
        train, val = split_bags(examples, 0.5, seed)
        for chunks in (SPECIMENS[:2], SPECIMENS[3:5]):
            assert len({c in val for c in chunks}) == 1, (seed, train, val)
        # Each class is validated (two specimens per class) and trained on.
        for cls in ("leaf", "twig"):
            assert any(cls in v for v in val) and any(cls in t for t in train)
        # Grouped by bag instead, the chunks do land apart for some seeds: the test can fail.
        by_bag = [e._replace(group=e.bag_id) for e in examples]
        _, val_by_bag = split_bags(by_bag, 0.5, seed)
        apart_by_bag += len({c in val_by_bag for c in SPECIMENS[:2]}) == 2
    assert apart_by_bag > 0


@pytest.fixture(scope="module")
def constant_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from constant_model import constant_features_model

    return constant_features_model(tmp_path_factory.mktemp("constant"), "leaf")


UNUSED = ("no effect: a features model has no encoders and runs on the CPU (--device, --half, "
          "--batch-size and [model] in the config are for fusion models)")


@pytest.mark.parametrize("command", ["view", "evaluate", "train", "train-config"])
def test_device_options_with_a_features_model_are_one_warning(
        command: str, constant_model: Path, bags: dict[str, Path], tmp_path: Path) -> None:
    """--device cuda / --half / [model] with a model that has no encoders: the run goes on
    (exit 0, the same output) and one warning line says they change nothing."""
    bag = sorted(bags["probe"].glob("*.bag"))[0]
    config = tmp_path / "cv.toml"
    config.write_text('[model]\ndevice = "cuda"\nhalf = true\n')
    device = ["--device", "cuda", "--half"]
    argv, prefix = {
        "view": ([bag, "--model", constant_model, "--save", tmp_path / "x.rrd", *device],
                 f"{constant_model}: "),
        "evaluate": (["evaluate", bag, "--model", constant_model, "--no-viewer", "--out",
                      tmp_path / "eval", *device], f"{constant_model}: "),
        "train": (["train", bags["probe"], "--kind", "features", "--out", tmp_path / "m",
                   "--epochs", "1", "--val", "0", *device], "--kind features: "),
        "train-config": (["train", bags["probe"], "--kind", "features", "--out", tmp_path / "m",
                          "--epochs", "1", "--val", "0", "--config", config],
                         "--kind features: "),
    }[command]
    status, _, stderr = run(argv)
    assert status == 0, stderr
    warnings = [line for line in stderr.splitlines() if "no effect" in line]
    assert warnings == [f"contact-viewer: warning: {prefix}device cuda and half precision have "
                        f"{UNUSED}"], stderr
    assert "Traceback" not in stderr
    # Leaving them out (or asking for what happens anyway) says nothing.
    plain = [a for a in argv if a not in ("--half", "--config", config)]
    again = {"cuda": "cpu", **{tmp_path / n: tmp_path / f"again-{n}" for n in ("x.rrd", "eval", "m")}}
    status, _, stderr = run([again.get(a, a) for a in plain])
    assert status == 0 and "no effect" not in stderr, stderr


def test_embed_with_a_features_model_is_refused(constant_model: Path, bags: dict[str, Path]
                                               ) -> None:
    """embed only runs encoders: with a features model it is an error (exit 4), whatever the
    device options."""
    status, _, stderr = run(["embed", bags["probe"], "--model", constant_model, "--device",
                             "cuda"])
    assert status == 4 and "has no encoders to embed with" in stderr, stderr
    assert len(stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("config", [False, True])
def test_fusion_without_encoders_names_the_options(config: bool, tmp_path: Path) -> None:
    start = tmp_path / "fusion.json"
    start.write_text('{"kind": "fusion"}')
    status, stdout, stderr = run(["train", tmp_path, "--kind", "fusion", "--out", tmp_path / "m",
                                  *(["--model-config", start] if config else [])])
    where = start if config else "a --model-config file"
    assert status == 4 and stdout == ""
    assert stderr.strip().splitlines() == [
        "contact-viewer: error: a fusion model needs at least one encoder: give --ast DIR, "
        f"--clap DIR and/or --vit FILE (or encoders.ast / encoders.clap / encoders.vit in "
        f"{where})"]
    assert not (tmp_path / "m").exists()

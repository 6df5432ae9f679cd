"""``model.window_map``: the evaluated windows on two principal components of the features
the model classified (numpy SVD), written as ``window_map.csv``; and ``report.md`` /
``report.json`` reading what to look at first (notes, ranked trials, confident errors with
their ``--at`` commands) before the tables."""

from __future__ import annotations

import csv
import json
import shlex
from pathlib import Path

import numpy as np
import pytest
from constant_model import constant_features_model
from model_pass import predict_bag

from contact_viewer.model import ModelCache, load_model
from contact_viewer.model.report import build_report, describe_model, open_command
from contact_viewer.model.report_files import write_report
from contact_viewer.model.window_map import MAP_COLUMNS, principal_components
from contact_viewer.synthetic import BagSpec, write_bag


def test_principal_components_find_the_spread_and_drop_constant_columns() -> None:
    rng = np.random.default_rng(0)
    t = np.r_[np.full(40, 5.0), np.full(40, -5.0)] + rng.normal(0, 0.1, 80)
    noise = rng.normal(0, 0.1, (80, 2))
    # Three columns that move together (in other units), and a constant fourth one.
    x = np.column_stack([t, 200 * t + noise[:, 0], -0.5 * t + noise[:, 1], np.full(80, 7.0)])
    scores, shares, used = principal_components(x)
    assert used == 3 and scores.shape == (80, 2)
    assert shares[0] > 0.99 and shares[0] + shares[1] <= 1.0 + 1e-9
    assert np.all(np.sign(scores[:40, 0]) == -np.sign(scores[40:, 0]))  # the clusters apart
    again, _, _ = principal_components(x[::-1])
    np.testing.assert_allclose(np.abs(again[::-1]), np.abs(scores), atol=1e-9)
    one, shares1, _ = principal_components(np.ones((5, 2)))
    assert not one.any() and shares1 == (0.0, 0.0)


def test_open_command_is_shell_quoted() -> None:
    cmd = open_command("my bags/run 1.bag", "models/it's", 3.25)
    assert shlex.split(cmd) == ["contact-viewer", "my bags/run 1.bag", "--model",
                                "models/it's", "--at", "3.250"]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """A leaf bag evaluated with a model that always says twig: every contact window wrong."""
    root = tmp_path_factory.mktemp("map")
    bag = write_bag(root / "probe_leaf1.bag", BagSpec(duration_s=6.0, contacts=((1.5, 4.0),),
                                                      width=32, height=24, fps=5.0)).path
    model_dir = constant_features_model(root / "twig_model", "twig")
    model = load_model(model_dir)
    result = predict_bag(bag, model, cache=ModelCache(root / "cache"))
    out = root / "report"
    write_report(out, build_report([result], describe_model(model)))
    return bag, model_dir, out


def test_window_map_csv_has_one_row_per_window(report_dir: tuple[Path, Path, Path]) -> None:
    bag, _, out = report_dir
    with (out / "window_map.csv").open() as f:
        rows = list(csv.DictReader(f))
    with (out / "predictions.csv").open() as f:
        predictions = list(csv.DictReader(f))
    assert tuple(rows[0]) == MAP_COLUMNS and len(rows) == len(predictions)
    for row, p in zip(rows, predictions, strict=True):
        assert row["bag"] == str(bag) and row["prediction"] == p["prediction"] == "twig"
        assert row["truth"] == p["truth"]
        centre = (float(p["t_start_s"]) + float(p["t_end_s"])) / 2
        assert float(row["t_s"]) == pytest.approx(centre, abs=1e-5)
        assert row["error"] == str(int(bool(p["truth"]) and p["truth"] != "twig"))
    xs = np.array([[float(r["x"]), float(r["y"])] for r in rows])
    assert np.ptp(xs[:, 0]) > 0  # the features spread the windows
    doc = json.loads((out / "report.json").read_text())
    assert doc["window_map"]["file"] == "window_map.csv"
    assert doc["window_map"]["n_windows"] == len(rows)


def test_report_md_puts_the_errors_and_their_commands_first(
        report_dir: tuple[Path, Path, Path]) -> None:
    bag, model_dir, out = report_dir
    md = (out / "report.md").read_text()
    assert md.index("Trials ranked by errors") < md.index("Most confident errors") \
        < md.index("Table I")
    doc = json.loads((out / "report.json").read_text())
    first = doc["most_confident_errors"][0]
    assert first["bag"] == str(bag)
    assert first["command"] == shlex.join(["contact-viewer", str(bag), "--model",
                                           str(model_dir), "--at",
                                           f"{first['t_center_s']:.3f}"])
    assert f"`{first['command']}`" in md.split("Table I")[0]
    # Its truth holds no twig or trunk window: their recall is undefined, and it says so.
    assert any(n.startswith("no trunk window in the truth") for n in doc["notes"])
    assert "**Note:** no twig window in the truth" in md


"""``contact-viewer BAG --model DIR`` read back from the .rrd, the summary recording, and
the plain view path staying free of torch."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun as rr
from model_pass import predict_bag
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.model import ModelCache, ModelConfig, load_model
from contact_viewer.model.bagpass import BagPredictions
from contact_viewer.model.features import feature_names
from contact_viewer.model.report import build_report, describe_model
from contact_viewer.session.timebase import Timebase
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.predictions import (
    SUMMARY_BINARY_CONFUSION,
    SUMMARY_CONFUSION,
    SUMMARY_REPORT,
    log_summary,
    prediction_segments,
)

HEAVY = ("torch", "transformers", "timm")


def random_features_model(directory: Path, seed: int = 0) -> Path:
    """A features model with random weights, saved as training saves one (no torch)."""
    from safetensors.numpy import save_file

    cfg = ModelConfig(kind="features", hidden=(8,))
    d = len(feature_names(cfg))
    rng = np.random.default_rng(seed)
    sizes = [d, 8, 4]
    tensors = {"feature_mean": np.zeros(d, np.float32), "feature_std": np.full(d, 10.0, np.float32)}
    for i in range(2):
        tensors[f"linears.{i}.weight"] = rng.standard_normal((sizes[i + 1], sizes[i])).astype(np.float32)
        tensors[f"linears.{i}.bias"] = rng.standard_normal(sizes[i + 1]).astype(np.float32)
    cfg.save(directory)
    save_file(tensors, str(directory / "model.safetensors"))
    return directory


class Rrd:
    """An .rrd's rows per entity, read back with ``rerun.chunk``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.store = RrdReader(path).stream().collect()
        self.entities = set(self.store.schema().entity_paths())

    def rows(self, entity: str, component: str, *, static: bool = False) -> pa.Table:
        table = self.store.reader(index=None if static else paths.TIMELINE,
                                  contents=entity).to_arrow_table()
        name = f"{entity}:{component}"
        if name not in table.column_names:
            return table.slice(0, 0)
        table = table.filter(pc.is_valid(table[name]))
        return table if static else table.sort_by(paths.TIMELINE)

    def series(self, entity: str, component: str) -> tuple[np.ndarray, list[Any]]:
        rows = self.rows(entity, component)
        times = np.asarray(rows[paths.TIMELINE].cast(pa.int64()).to_numpy(), np.int64)
        values = [v[0] if isinstance(v, list) and len(v) == 1 else v
                  for v in rows[f"{entity}:{component}"].to_pylist()]
        return times, values


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    from contact_viewer.synthetic import BagSpec, write_bag

    path = tmp_path_factory.mktemp("view_model") / "probe_trunk1.bag"
    return write_bag(path, BagSpec(label="trunk", duration_s=6.0, contacts=((1.5, 3.5),),
                                   width=160, height=120, seed=2))


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # Seed 0 on this bag: ambient and twig predicted, half the windows wrong.
    return random_features_model(tmp_path_factory.mktemp("model"), seed=0)


def run_cli_child(argv: list[str], cache: Path) -> tuple[int, str, list[str]]:
    """``contact-viewer ARGV`` in a child process: (status, stdout, heavy modules imported)."""
    code = ("import json, sys; from contact_viewer.cli import main\n"
            f"status = main({argv!r})\n"
            f"print(status, json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))")
    env = {**os.environ, "CONTACT_VIEWER_CACHE": str(cache)}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    status, heavy = last.split(" ", 1)
    return int(status), proc.stdout, json.loads(heavy)


@pytest.fixture(scope="module")
def viewed(bag: BagTruth, model_dir: Path, tmp_path_factory: pytest.TempPathFactory
           ) -> tuple[Rrd, BagPredictions]:
    """``contact-viewer BAG --model DIR --save x.rrd`` in a child process, and the library's
    predictions of the same bag to compare with."""
    out = tmp_path_factory.mktemp("rrd") / "x.rrd"
    status, stdout, heavy = run_cli_child([str(bag.path), "--model", str(model_dir), "--save",
                                           str(out)], out.parent / "cache")
    assert status == 0 and "disagree with the intervals" in stdout, stdout
    assert heavy == [], f"a features model's view imported {heavy}"
    expected = predict_bag(bag.path, load_model(model_dir))
    return Rrd(out), expected


def test_probabilities_one_series_per_class_at_window_centres(viewed: tuple[Rrd, BagPredictions]
                                                              ) -> None:
    rrd, expected = viewed
    centres = expected.centres_ns()
    for j, c in enumerate(expected.classes):
        t, values = rrd.series(paths.model_probability(c), "Scalars:scalars")
        assert len(t) == len(expected) > 10, "one point per window"
        np.testing.assert_array_equal(t, centres)
        np.testing.assert_allclose(values, expected.predictions.probabilities[:, j], atol=1e-6)


def test_prediction_lane_holds_each_windows_class(viewed: tuple[Rrd, BagPredictions]) -> None:
    rrd, expected = viewed
    times, states = rrd.series(paths.MODEL_PREDICTION, "StateChange:state")
    assert len(times) > 0
    for centre, label in zip(expected.centres_ns(), expected.predicted, strict=True):
        i = int(np.searchsorted(times, centre, side="right")) - 1
        assert i >= 0 and states[i] == label, (centre, label)
    # The lane ends after the last window's slot.
    assert states[-1] == "" and times[-1] > expected.centres_ns()[-1]
    # It sits beside the ground truth lane, and the truth came from the segmentation.
    assert paths.SEGMENTS_AUTO in rrd.entities and expected.truth_source == "segmentation"


def test_error_markers_and_events_exactly_where_truth_differs(
        viewed: tuple[Rrd, BagPredictions]) -> None:
    rrd, expected = viewed
    wrong = expected.errors()
    assert 0 < wrong.sum() < len(expected), "a random model gets some windows right, some wrong"
    want = expected.centres_ns()[wrong]
    t, values = rrd.series(paths.MODEL_ERRORS, "Scalars:scalars")
    np.testing.assert_array_equal(t, want)
    np.testing.assert_allclose(values, expected.predictions.confidence[wrong], atol=1e-6)
    t_ev, texts = rrd.series(paths.MODEL_ERROR_EVENTS, "TextLog:text")
    np.testing.assert_array_equal(t_ev, want)
    for k, i in enumerate(np.flatnonzero(wrong).tolist()):
        conf = float(expected.predictions.confidence[i])
        assert texts[k].startswith(f"{expected.truth[i]} -> {expected.predicted[i]} "
                                   f"(confidence {conf:.2f})"), texts[k]


def test_cli_sends_a_blueprint(viewed: tuple[Rrd, BagPredictions]) -> None:
    rrd, _ = viewed
    blueprints = list(RrdReader(rrd.path).blueprints())
    assert blueprints and all(b.application_id == paths.APP_ID for b in blueprints)


def test_lane_slots_touch_and_merge() -> None:
    from contact_viewer.model import Predictions
    from contact_viewer.segments.windows import plan_windows

    wins = plan_windows(3.0, [], window_s=0.8, stride_s=0.4)  # 6 windows
    probs = np.eye(4, dtype=np.float32)[[0, 0, 1, 3, 3, 3]]
    result = BagPredictions(bag=Path("x.bag"), windows=wins, truth=[None] * 6,
                            predictions=Predictions(("leaf", "twig", "trunk", "ambient"), probs),
                            timebase=Timebase(start_ns=0, audio_start_ns=NS_PER_S,
                                              sample_rate=16000), truth_source="given")
    segs = prediction_segments(result)
    assert [s.label for s in segs] == ["leaf", "twig", "ambient"]
    # Slots: centre (0.4 ... 2.4 s after the first sample, which is 1 s into the bag) ± 0.2 s.
    assert segs[0].start_s == pytest.approx(1.0 + 0.2)
    assert segs[-1].end_s == pytest.approx(1.0 + 2.4 + 0.2)
    assert all(a.end_s == pytest.approx(b.start_s) for a, b in itertools.pairwise(segs))


def test_summary_recording_holds_pictures_and_report(bag: BagTruth, model_dir: Path,
                                                     tmp_path: Path) -> None:
    model = load_model(model_dir)
    result = predict_bag(bag.path, model, cache=ModelCache(tmp_path / "cache"))
    report = build_report([result], describe_model(model))
    out = tmp_path / "summary.rrd"
    rec = rr.RecordingStream(paths.APP_ID, recording_id="summary")
    rec.save(out)
    log_summary(rec, report)
    rec.flush()
    rec.disconnect()
    rrd = Rrd(out)
    for entity in (SUMMARY_CONFUSION, SUMMARY_BINARY_CONFUSION):
        assert rrd.rows(entity, "Image:buffer", static=True).num_rows == 1

    def document(entity: str) -> str:
        (text,) = rrd.rows(entity, "TextDocument:text", static=True)[
            f"{entity}:TextDocument:text"].to_pylist()
        return str(text[0] if isinstance(text, list) else text)

    assert "Table I" in document(SUMMARY_REPORT)
    review = document(paths.SUMMARY_REVIEW)
    # First the trials ranked by errors, then the most confident errors with their commands.
    assert review.index("Trials ranked by errors") < review.index("Most confident errors")
    assert "Table I" not in review and bag.path.name in review
    errors = report.confident_errors()
    assert errors and f"{errors[0]['t_start_s']:.2f}" in review
    assert f"`{errors[0]['command']}`" in review
    assert errors[0]["command"] == (f"contact-viewer {bag.path} --model {model_dir} --at "
                                    f"{errors[0]['t_center_s']:.3f}")
    # The map: one point per window, a ring under each error whose label is its command.
    points = rrd.rows(paths.SUMMARY_MAP_WINDOWS, "Points2D:positions", static=True)[
        f"{paths.SUMMARY_MAP_WINDOWS}:Points2D:positions"].to_pylist()[0]
    assert len(points) == len(result)
    rings = rrd.rows(paths.SUMMARY_MAP_ERRORS, "Points2D:labels", static=True)[
        f"{paths.SUMMARY_MAP_ERRORS}:Points2D:labels"].to_pylist()[0]
    assert len(rings) == int(result.errors().sum())
    assert errors[0]["command"] in " ".join(rings)


def test_plain_view_imports_no_torch(bag: BagTruth, tmp_path: Path) -> None:
    """``contact-viewer BAG`` (no --model) imports no torch / transformers / timm; the
    ``--model`` view of a features model is checked the same way by the ``viewed`` fixture."""
    status, _, heavy = run_cli_child([str(bag.path), "--save", str(tmp_path / "x.rrd")],
                                     tmp_path / "cache")
    assert status == 0 and heavy == [], heavy


def test_the_summary_map_is_framed_on_every_point() -> None:
    from contact_viewer.model.window_map import WindowMap, window_map
    from contact_viewer.viewer.predictions import map_bounds

    assert window_map([]) is None
    xy = np.random.default_rng(1).normal(0, 3, (50, 2))
    wmap = WindowMap(bags=("b",) * 50, t_s=np.zeros(50), xy=xy, truth=(None,) * 50,
                     prediction=("leaf",) * 50, confidence=np.ones(50), explained=(0.5, 0.2),
                     n_features=3)
    x0, x1, y0, y1 = map_bounds(wmap)
    assert x0 < xy[:, 0].min() and x1 > xy[:, 0].max()
    assert y0 < (-xy[:, 1]).min() and y1 > (-xy[:, 1]).max()  # logged with y flipped

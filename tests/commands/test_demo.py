"""``commands.demo``: the demo bag viewed, and the model pass end to end, as a script calls
them."""

from __future__ import annotations

from pathlib import Path

import pytest
from command_bags import waveform_samples

from contact_viewer.commands.demo import (
    MODEL_DEMO_BAGS,
    DemoSettings,
    ModelDemoSettings,
    demo,
    model_demo,
)
from contact_viewer.commands.view import ViewerOutput
from contact_viewer.synthetic import BagSpec

pytestmark = pytest.mark.usefixtures("isolated")


def test_demo_writes_its_bag_once_and_returns_its_recording(tmp_path: Path) -> None:
    out = tmp_path / "rec.rrd"
    settings = DemoSettings(out=tmp_path / "demo", label="twig", seed=4,
                            output=ViewerOutput(save=out))
    first = demo(settings)
    bag = tmp_path / "demo" / "demo_probe_twig1.bag"
    assert first.recordings == [out] and bag.exists()
    assert waveform_samples(out) > 0
    assert first.shown[0].label == "twig"
    assert first.shown[0].contact_intervals == len(BagSpec().contacts)  # the demo's prods
    written = bag.stat().st_mtime_ns
    second = demo(settings)
    assert second.recordings == [out] and bag.stat().st_mtime_ns == written


def test_model_demo_trains_on_the_probe_bags_and_evaluates_the_robot_bags(
        tmp_path: Path) -> None:
    run = model_demo(ModelDemoSettings(out=tmp_path, seed=1, viewer=False,
                                       output=ViewerOutput(save=tmp_path / "ignored")))
    assert run.exit_status == 0
    assert (len(run.probe), len(run.robot)) == (MODEL_DEMO_BAGS["probe"], MODEL_DEMO_BAGS["robot"])
    assert {e["bag"] for e in run.training.record["bags"]} == {str(p) for p in run.probe}
    report = run.evaluation.report
    assert report is not None and sorted(r.bag for r in report.results) == sorted(run.robot)
    assert run.evaluation.recordings == [] and not (tmp_path / "ignored").exists()
    assert (tmp_path / "model-demo" / "report" / "report.json") in run.evaluation.written

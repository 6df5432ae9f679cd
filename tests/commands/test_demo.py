"""``commands.demo``: the demo bag viewed, and the model pass end to end, as a script calls
them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from command_bags import waveform_points
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import SOUNDDEVICE_AUDIO_DATA, SOUNDDEVICE_AUDIO_INFO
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
    assert waveform_points(out).size > 0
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


def test_demo_as_sounddevice_ros_writes_the_labs_bag_and_shows_its_audio(tmp_path: Path) -> None:
    out = tmp_path / "rec.rrd"
    result = demo(DemoSettings(out=tmp_path / "demo", recorder="sounddevice_ros",
                               output=ViewerOutput(save=out)))
    bag = tmp_path / "demo" / "demo_sounddevice_ros_probe_leaf1.bag"
    # The bag as rosbags alone reads it: sounddevice_ros's own types, 44.1 kHz stereo float32.
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/audio"].msgtype == SOUNDDEVICE_AUDIO_DATA
        assert conns["/audio_info"].msgtype == SOUNDDEVICE_AUDIO_INFO
        _, _, raw = next(reader.messages(connections=[conns["/audio"]]))
        block: Any = reader.deserialize(raw, SOUNDDEVICE_AUDIO_DATA)
        _, _, raw = next(reader.messages(connections=[conns["/audio_info"]]))
        info: Any = reader.deserialize(raw, SOUNDDEVICE_AUDIO_INFO)
    assert block.data.dtype == np.float32 and block.data.size == 1024 * 2
    assert (info.num_channels, info.sample_rate) == (2, 44100)
    # Opened like any bag: its audio is in the recording and the demo's prods are found.
    assert result.recordings == [out]
    assert waveform_points(out).size > 0
    assert result.shown[0].contact_intervals == len(BagSpec().contacts)

"""Each recorder's bag, written by the synthetic writer as the recorder writes it, through
the command line: ``info --json``, ``segment`` (the label file names the recorder and the
stamp convention), ``dataset`` from its label file and ``view --save`` (a real .rrd read
back)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.synthetic import BagTruth

CLI = [sys.executable, "-m", "contact_viewer"]
#: recorder, ROS version, options the reader needs.
CASES = [
    ("sounddevice_ros", 1, ()),
    ("foxglove_raw_audio", 2, ()),
    ("naoqi", 1, ()),
    ("generic", 2, ("--audio-topic", "/contact_mic/block", "--audio-rate", "{rate}",
                    "--audio-channels", "{channels}")),
]


def _run(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=180, check=False)


@pytest.mark.parametrize(("recorder", "ros_version", "extra"), CASES)
def test_recorder_bag_through_the_cli(make_bag: Callable[..., BagTruth], tmp_path: Path,
                                      recorder: str, ros_version: int,
                                      extra: tuple[str, ...]) -> None:
    truth = make_bag(recorder=recorder, ros_version=ros_version, label="twig",
                     duration_s=8.0, contacts=((2.0, 3.5), (5.0, 6.5)), width=32, height=24)
    options = [a.format(rate=truth.sample_rate, channels=truth.channels) for a in extra]

    info = _run("info", "--json", truth.path, *options, cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    summary = json.loads(info.stdout)
    audio = summary["audio"]
    assert (audio["sample_rate"], audio["channels"], audio["recorder"], audio["stamp"]) == (
        truth.sample_rate, truth.channels, recorder, "end")
    assert summary["roles"]["recorder"] == recorder
    assert summary["roles"]["audio"] == truth.audio_topic

    labels = tmp_path / "labels"
    seg = _run("segment", truth.path, "--labels-dir", labels, *options, cwd=tmp_path)
    assert seg.returncode == 0, seg.stderr
    (label_file,) = labels.glob("*.contact.json")
    doc = json.loads(label_file.read_text())
    reading = doc["reading"]
    assert (reading["recorder"], reading["stamp"], reading["clock"]) == (
        recorder, "end", "receive")
    found = [(s["start_s"], s["end_s"]) for s in doc["segments"] if s["contact"]]
    assert len(found) == len(truth.contacts_s), found
    for (s, e), (ps, pe) in zip(found, truth.contacts_s, strict=True):
        assert abs(s - ps) <= 0.1 and abs(e - pe) <= 0.1

    dataset = _run("dataset", truth.path, "--labels-dir", labels, "--out", tmp_path / "ds",
                   *options, cwd=tmp_path)
    assert dataset.returncode == 0, dataset.stderr
    rows = (tmp_path / "ds" / "dataset.csv").read_text().splitlines()[1:]
    assert {r.split(",")[2] for r in rows} == {"ambient", "twig"}

    rrd = tmp_path / "view.rrd"
    view = _run(truth.path, "--save", rrd, *options, cwd=tmp_path)
    assert view.returncode == 0, view.stderr
    chunks = RrdReader(rrd).stream().filter(content=paths.AUDIO_WAVEFORM).to_chunks()
    assert sum(c.to_record_batch().num_rows for c in chunks if not c.is_static) > 0

"""``commands.view.view_bags`` and ``commands.demo.demo`` as a script calls them: the .rrd
files they return read back with what the bag holds."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pytest
from command_bags import ROBOT_READ, assert_planted
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.commands.demo import DemoSettings, demo
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, view_bags
from contact_viewer.errors import ConfigError
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.synthetic import BagSpec, BagTruth
from contact_viewer.units import NS_PER_S


def _store(rrd: Path) -> object:
    reader = RrdReader(rrd)
    assert len(list(reader.recordings())) == 1
    return reader.stream().collect()


def waveform_samples(rrd: Path) -> int:
    """Samples logged on the raw waveform entity of a saved recording."""
    table = _store(rrd).reader(index=paths.TIMELINE,  # type: ignore[attr-defined]
                               contents=paths.AUDIO_WAVEFORM).to_arrow_table()
    column = f"{paths.AUDIO_WAVEFORM}:Scalars:scalars"
    return int(pc.sum(pc.is_valid(table[column])).as_py())


def contact_lane(rrd: Path, start_ns: int) -> list[tuple[float, float]]:
    """The contact intervals of the interval lane, seconds from the bag's first message."""
    table = _store(rrd).reader(index=paths.TIMELINE,  # type: ignore[attr-defined]
                               contents=paths.SEGMENTS_AUTO).to_arrow_table()
    column = f"{paths.SEGMENTS_AUTO}:StateChange:state"
    assert column in table.column_names, table.column_names
    table = table.filter(pc.is_valid(table[column])).sort_by(paths.TIMELINE)
    rows = [(t, v) for t, v in zip(np.asarray(table[paths.TIMELINE].cast("int64").to_numpy(),
                                              np.int64).tolist(),
                                   table[column].to_pylist(), strict=True) if v]  # no clears
    times = [t for t, _ in rows]
    states = [v[0] if isinstance(v, list) else v for _, v in rows]
    out: list[tuple[float, float]] = []
    for i, (t, state) in enumerate(zip(times, states, strict=True)):
        if state and state != AMBIENT:
            end = times[i + 1] if i + 1 < len(times) else t
            out.append(((t - start_ns) / NS_PER_S, (end - start_ns) / NS_PER_S))
    return out


def test_view_bags_returns_the_rrd_with_every_planted_sample_and_contact(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    out = tmp_path / "x.rrd"
    result = view_bags([probe_bag.path], ViewCommandSettings(output=ViewerOutput(save=out)))
    assert result.recordings == [out] and result.failures == [] and result.exit_status == 0
    assert waveform_samples(out) == probe_bag.n_audio_samples
    assert_planted(contact_lane(out, probe_bag.start_ns))
    shown = result.shown[0]
    assert shown.recording == out and shown.label == probe_bag.label
    assert shown.contact_intervals == len(probe_bag.contacts_s)
    assert shown.duration_s == pytest.approx((probe_bag.end_ns - probe_bag.start_ns) / NS_PER_S,
                                             abs=1e-6)


def test_a_robot_bag_needs_the_recorder_format_and_keeps_every_sample(
        robot_bag: BagTruth, tmp_path: Path) -> None:
    out = tmp_path / "robot.rrd"
    settings = ViewCommandSettings(output=ViewerOutput(save=out),
                                   session=BagSettings(read=ROBOT_READ))
    result = view_bags([robot_bag.path], settings)
    assert result.recordings == [out]
    assert waveform_samples(out) == robot_bag.n_audio_samples  # per channel: the mono mix
    assert_planted(contact_lane(out, robot_bag.start_ns))


def test_a_folder_with_a_broken_bag_saves_the_good_one_and_names_the_bad(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    folder = tmp_path / "data"
    folder.mkdir()
    shutil.copy(probe_bag.path, folder / "good_leaf1.bag")
    (folder / "broken_leaf2.bag").write_bytes(b"#ROSBAG V2.0\nnot a bag")
    progress = Progress()
    result = view_bags([folder], ViewCommandSettings(output=ViewerOutput(save=tmp_path / "rrd")),
                       progress)
    assert result.recordings == [tmp_path / "rrd" / "good_leaf1.rrd"]
    assert waveform_samples(result.recordings[0]) == probe_bag.n_audio_samples
    assert [f.path.name for f in result.failures] == ["broken_leaf2.bag"]
    assert result.exit_status == 2 == result.failures[0].exit_code
    assert not (tmp_path / "rrd" / "broken_leaf2.rrd").exists(), "no half-written recording"
    errors = [m for m in progress.messages if m.startswith("error:")]
    assert len(errors) == 1 and "broken_leaf2.bag" in errors[0]


def test_one_output_only() -> None:
    with pytest.raises(ConfigError, match="save and serve"):
        ViewerOutput(save=Path("x.rrd"), serve=True)


def test_demo_writes_its_bag_once_and_returns_its_recording(tmp_path: Path) -> None:
    out = tmp_path / "rec.rrd"
    settings = DemoSettings(out=tmp_path / "demo", label="twig", seed=4,
                            output=ViewerOutput(save=out))
    first = demo(settings)
    bag = tmp_path / "demo" / "demo_probe_twig1.bag"
    assert first.recordings == [out] and bag.exists()
    assert first.shown[0].label == "twig"
    assert first.shown[0].contact_intervals == len(BagSpec().contacts)  # the demo's prods
    written = bag.stat().st_mtime_ns
    second = demo(settings)
    assert second.recordings == [out] and bag.stat().st_mtime_ns == written

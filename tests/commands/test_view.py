"""``commands.view.view_bags`` as a script calls it: the .rrd files it returns read back with
what the bag holds."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from command_bags import ROBOT_READ, assert_planted, audio_bins, contact_lane, waveform_bins

from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, view_bags
from contact_viewer.errors import ConfigError
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S


def test_view_bags_returns_the_rrd_with_every_planted_millisecond_and_contact(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    out = tmp_path / "x.rrd"
    result = view_bags([probe_bag.path], ViewCommandSettings(output=ViewerOutput(save=out)))
    assert result.recordings == [out] and result.failures == [] and result.exit_status == 0
    assert waveform_bins(out, probe_bag) == audio_bins(probe_bag)
    assert_planted(contact_lane(out, probe_bag.start_ns))
    shown = result.shown[0]
    assert shown.recording == out and shown.label == probe_bag.label
    assert shown.contact_intervals == len(probe_bag.contacts_s)
    assert shown.duration_s == pytest.approx((probe_bag.end_ns - probe_bag.start_ns) / NS_PER_S,
                                             abs=1e-6)


def test_a_robot_bag_needs_the_recorder_format_and_keeps_every_millisecond(
        robot_bag: BagTruth, tmp_path: Path) -> None:
    out = tmp_path / "robot.rrd"
    settings = ViewCommandSettings(output=ViewerOutput(save=out),
                                   session=BagSettings(read=ROBOT_READ))
    result = view_bags([robot_bag.path], settings)
    assert result.recordings == [out]
    assert waveform_bins(out, robot_bag) == audio_bins(robot_bag)  # the mono mix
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
    assert waveform_bins(result.recordings[0], probe_bag) == audio_bins(probe_bag)
    assert [f.path.name for f in result.failures] == ["broken_leaf2.bag"]
    assert result.exit_status == 2 == result.failures[0].exit_code
    assert not (tmp_path / "rrd" / "broken_leaf2.rrd").exists(), "no half-written recording"
    errors = [m for m in progress.messages if m.startswith("error:")]
    assert len(errors) == 1 and "broken_leaf2.bag" in errors[0]


def test_one_output_only() -> None:
    with pytest.raises(ConfigError, match="save and serve"):
        ViewerOutput(save=Path("x.rrd"), serve=True)

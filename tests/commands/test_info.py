"""``commands.info.bag_info`` as a script calls it: what it returns is what the bag holds."""

from __future__ import annotations

from pathlib import Path

import pytest
from command_bags import ROBOT_READ

from contact_viewer.commands.info import InfoSettings, bag_info
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S


def _check(summary: dict, truth: BagTruth) -> None:
    audio = summary["audio"]
    assert (audio["sample_rate"], audio["channels"], audio["samples"]) == (
        truth.sample_rate, truth.channels, truth.n_audio_samples)
    # Receive times mark buffer ends: sample 0 lies one buffer before the first audio message.
    assert audio["offset_s"] == pytest.approx((truth.audio_t0_ns - truth.start_ns) / NS_PER_S,
                                              abs=1e-6)
    assert summary["images"]["count"] == len(truth.image_times_ns)
    assert summary["wrench"]["count"] == truth.n_wrench
    assert summary["label"] == truth.label


def test_one_bag_named_is_one_summary_of_what_was_planted(probe_bag: BagTruth) -> None:
    result = bag_info([probe_bag.path])
    assert result.single and result.exit_status == 0 and len(result.summaries) == 1
    _check(result.summaries[0], probe_bag)


def test_the_robot_recorder_format_is_used_and_a_folder_is_a_list(
        robot_bag: BagTruth, tmp_path: Path) -> None:
    result = bag_info([robot_bag.path.parent, tmp_path], InfoSettings(read=ROBOT_READ))
    assert not result.single and len(result.summaries) == 1
    _check(result.summaries[0], robot_bag)
    assert [f.path for f in result.failures] == [tmp_path], "a folder holding no bag"
    assert result.exit_status == 2


def test_the_printed_first_sample_is_in_seconds_from_the_bags_start(
        tmp_path: Path) -> None:
    """A bag whose first message is an audio buffer received at its end: the printed first
    sample lies one 4096-sample buffer before the bag's start, in the seconds every other
    text uses."""
    import dataclasses
    import re

    from command_bags import probe_spec

    from contact_viewer.streams.summary import format_summary
    from contact_viewer.synthetic import write_bag

    truth = write_bag(tmp_path / "probe_leaf1.bag",
                      dataclasses.replace(probe_spec(), wrench=False))
    [summary] = bag_info([truth.path]).summaries
    match = re.search(r"first sample at ([-+]\d+\.\d+) s \(seconds from the bag's first "
                      r"message", format_summary(summary))
    assert match is not None, format_summary(summary)
    planted = (truth.audio_t0_ns - truth.start_ns) / NS_PER_S
    assert planted < -0.18 and float(match.group(1)) == pytest.approx(planted, abs=0.0005)

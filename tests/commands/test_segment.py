"""``commands.segment.segment_bags`` as a script calls it: results with the planted contacts,
label files written, kept unchanged, or not written at all."""

from __future__ import annotations

from pathlib import Path

import pytest
from command_bags import ROBOT_READ, assert_planted
from lock_holder import lock_held_elsewhere

from contact_viewer.commands.progress import Progress
from contact_viewer.commands.segment import SegmentSettings, segment_bags, summary_table
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError
from contact_viewer.labels.store import label_path, load_labels
from contact_viewer.synthetic import BagTruth

pytestmark = pytest.mark.usefixtures("isolated")


def _contacts(result: object) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in result.segments if s.contact]  # type: ignore[attr-defined]


def test_segment_bags_writes_label_files_with_the_planted_contacts(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    settings = SegmentSettings(session=BagSettings(labels_dir=tmp_path / "labels"))
    run = segment_bags([probe_bag.path], settings)
    assert run.single and not run.interrupted and run.exit_status == 0
    [result] = run.results
    assert result.status == "new"
    assert_planted(_contacts(result))
    assert {s.label for s in result.segments if s.contact} == {probe_bag.label}
    assert result.label_file is not None and result.label_file.parent == tmp_path / "labels"
    stored = load_labels(result.label_file, expected_fingerprint=None)
    assert stored is not None
    assert_planted([(s.start_s, s.end_s) for s in stored.segments if s.contact])
    # The force sensor pressed where the audio says contact: little disagreement.
    assert result.disagreement_s is not None and result.disagreement_s < 0.5
    again = segment_bags([probe_bag.path], settings)
    assert [r.status for r in again.results] == ["unchanged"]
    assert "1 bag: 1 unchanged" in summary_table(again.results)


def test_no_write_reports_the_robot_contacts_and_writes_nothing(
        robot_bag: BagTruth, tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    settings = SegmentSettings(session=BagSettings(read=ROBOT_READ, labels_dir=labels),
                               write=False)
    progress = Progress()
    run = segment_bags([robot_bag.path], settings, progress)
    [result] = run.results
    assert result.status == "new" and not labels.exists()
    assert_planted(_contacts(result))
    assert "(--no-write: nothing written)" in summary_table(run.results, dry_run=True)


def test_an_unreadable_bag_is_an_error_result_and_the_others_still_run(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    bad = tmp_path / "broken_leaf2.bag"
    bad.write_bytes(b"#ROSBAG V2.0\nnot a bag")
    progress = Progress()
    run = segment_bags([probe_bag.path, bad],
                       SegmentSettings(session=BagSettings(labels_dir=tmp_path / "labels")),
                       progress)
    assert [r.status for r in run.results] == ["new", "error"]
    assert run.exit_status == 2 == run.results[1].exit_code
    assert [m for m in progress.messages if m.startswith("error:")] == [
        f"error: {run.results[1].error}"]


def test_jobs_must_not_be_negative() -> None:
    with pytest.raises(ConfigError, match="--jobs -1"):
        SegmentSettings(jobs=-1)


def test_segment_leaves_a_label_file_an_editor_holds(probe_bag: BagTruth,
                                                     tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    settings = SegmentSettings(session=BagSettings(labels_dir=labels))
    path = label_path(probe_bag.path, labels)
    with lock_held_elsewhere(path) as pid:
        run = segment_bags([probe_bag.path], settings)
        [result] = run.results
        assert result.status == "error" and run.exit_status != 0
        assert str(path) in str(result.error) and f"process {pid}" in str(result.error)
        assert not path.exists()
    # The editor closed: the same command writes it.
    [result] = segment_bags([probe_bag.path], settings).results
    assert result.status == "new" and path.is_file()

"""What a bag is, one definition: suffixes in any case, ROS 2 folders, finding bags in folders.

Renamed copies (``RUN.BAG`` from a FAT stick, ``take.MCAP``) must be found in a folder AND open
when named, the same bag either way; a folder is a ROS 2 bag only with a ``metadata.yaml``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from contact_viewer.bag.discover import bag_stem, find_bags, is_ros2_folder
from contact_viewer.bag.open import check_path, open_bag
from contact_viewer.errors import BagError
from contact_viewer.labels.store import label_name
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth


def _topics(path: Path) -> dict[str, str]:
    with open_bag(path) as opened:
        return {c.topic: c.msgtype for c in opened.reader.connections}  # type: ignore[attr-defined]


def test_upper_case_ros1_bag_named_reads_the_planted_audio(ros1_bag: BagTruth,
                                                           tmp_path: Path) -> None:
    upper = tmp_path / "RUN_LEAF1.BAG"
    shutil.copy(ros1_bag.path, upper)
    check_path(upper)
    data = read_bag(upper)
    assert data.audio is not None
    assert data.audio.n_samples == ros1_bag.n_audio_samples
    assert data.audio.sample_rate == ros1_bag.sample_rate
    assert data.image_times_ns.size == ros1_bag.image_times_ns.size
    assert _topics(upper) == ros1_bag.topics


def test_upper_case_bare_mcap_and_ros2_folder_named_like_a_ros1_bag(mcap_bag: BagTruth,
                                                                    tmp_path: Path) -> None:
    (mcap,) = mcap_bag.path.glob("*.mcap")
    upper = tmp_path / "TAKE_TWIG1.MCAP"
    shutil.copy(mcap, upper)
    assert _topics(upper) == mcap_bag.topics
    folder = tmp_path / "take_twig1.bag"  # `ros2 bag record -o take_twig1.bag` makes a folder
    shutil.copytree(mcap_bag.path, folder)
    assert is_ros2_folder(folder)
    data = read_bag(folder)
    assert data.audio is not None and data.audio.n_samples == mcap_bag.n_audio_samples


def test_damaged_upper_case_bag_is_recovered(ros1_bag: BagTruth, tmp_path: Path) -> None:
    raw = ros1_bag.path.read_bytes()
    cut = tmp_path / "CUT_LEAF1.BAG"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    data = read_bag(cut)
    assert data.audio is not None and 0 < data.audio.n_samples < ros1_bag.n_audio_samples
    assert any(str(cut) in w and "damaged" in w for w in data.warnings)


def test_a_folder_is_searched_with_the_same_definition(ros1_bag: BagTruth, mcap_bag: BagTruth,
                                                       tmp_path: Path) -> None:
    top = tmp_path / "dataset"
    planted = {
        "upper": top / "RUN_LEAF1.BAG",
        "mixed": top / "sub" / "probe_twig1.Bag",
        "ros2": top / "sub" / "deeper" / "ros2_trunk1",
        "bare": top / "loose" / "clip_leaf1.MCAP",
    }
    for key in ("upper", "mixed"):
        planted[key].parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ros1_bag.path, planted[key])
    shutil.copytree(mcap_bag.path, planted["ros2"])
    planted["bare"].parent.mkdir(parents=True)
    shutil.copy(next(mcap_bag.path.glob("*.mcap")), planted["bare"])
    (top / ".hidden").mkdir()
    shutil.copy(ros1_bag.path, top / ".hidden" / "skipped_leaf1.bag")
    (top / "notes.txt").write_text("not a bag")
    (top / "sub" / "metadata.yml").write_text("not a ROS 2 folder's file name")

    bags, problems = find_bags([top])
    assert problems == []
    assert bags == sorted(planted.values(), key=str)  # not the storage file inside ros2_trunk1
    source = {"upper": ros1_bag, "mixed": ros1_bag, "ros2": mcap_bag, "bare": mcap_bag}
    for key, bag in planted.items():  # every bag found in a folder also opens when named
        check_path(bag)
        assert _topics(bag) == source[key].topics, key


def test_a_folder_without_metadata_is_not_a_ros2_bag(mcap_bag: BagTruth, tmp_path: Path) -> None:
    loose = tmp_path / "loose"
    loose.mkdir()
    mcap = loose / "clip_twig1.mcap"
    shutil.copy(next(mcap_bag.path.glob("*.mcap")), mcap)
    assert not is_ros2_folder(loose)
    with pytest.raises(BagError, match=r"no metadata\.yaml") as err:
        check_path(loose)
    assert err.value.path == loose and err.value.exit_code == 2
    assert find_bags([loose]) == ([mcap], [])
    empty = tmp_path / "empty"
    empty.mkdir()
    bags, problems = find_bags([empty, mcap])
    assert bags == [mcap]
    assert len(problems) == 1 and problems[0].path == empty


def test_names_drop_one_bag_suffix_in_any_case(tmp_path: Path) -> None:
    assert bag_stem(tmp_path / "RUN.BAG") == "RUN"
    assert bag_stem(tmp_path / "take.2024-05-01.Mcap") == "take.2024-05-01"
    assert bag_stem(tmp_path / "notes.txt") == "notes.txt"
    assert label_name(tmp_path / "RUN.BAG") == "RUN.contact.json"
    folder = tmp_path / "rosbag2_2024_05_01-10.00.00"
    folder.mkdir()
    assert bag_stem(folder) == folder.name

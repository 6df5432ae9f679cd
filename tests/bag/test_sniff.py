"""Files told by their content: every bag kind whatever its name, compressed files and other
formats named for what they are."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from junk_files import JUNK_KINDS, junk_file

from contact_viewer.bag.open import check_path, open_bag
from contact_viewer.bag.sniff import bag_storage
from contact_viewer.errors import BagError
from contact_viewer.synthetic import BagTruth


@pytest.mark.parametrize("kind", JUNK_KINDS)
def test_junk_named_bag_says_what_it_is(kind: str, ros1_bag: BagTruth, tmp_path: Path) -> None:
    path, said = junk_file(kind, ros1_bag.path, tmp_path)
    for check in (check_path, bag_storage):
        with pytest.raises(BagError) as err:
            check(path)
        assert err.value.path == path and err.value.message == said and err.value.exit_code == 2
    with pytest.raises(BagError, match="not a bag"), open_bag(path):
        pass


def _topics(path: Path) -> dict[str, str]:
    with open_bag(path) as opened:
        return {c.topic: c.msgtype for c in opened.reader.connections}  # type: ignore[attr-defined]


def _count(path: Path) -> int:
    with open_bag(path) as opened:
        return sum(1 for _ in opened.reader.messages())  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", ["take_twig1.bag", "take_twig1", "take_twig1.dat"])
def test_mcap_read_as_mcap_whatever_its_name(name: str, mcap_bag: BagTruth,
                                             tmp_path: Path) -> None:
    (mcap,) = mcap_bag.path.glob("*.mcap")
    renamed = tmp_path / name
    shutil.copy(mcap, renamed)
    assert bag_storage(renamed) == ".mcap" and check_path(renamed) == ".mcap"
    assert _topics(renamed) == mcap_bag.topics
    assert _count(renamed) == _count(mcap)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # read in place, no copy


@pytest.mark.parametrize("name", ["run_leaf1", "run_leaf1.mcap"])
def test_ros1_bag_read_as_ros1_whatever_its_name(name: str, ros1_bag: BagTruth,
                                                 tmp_path: Path) -> None:
    renamed = tmp_path / name
    shutil.copy(ros1_bag.path, renamed)
    assert bag_storage(renamed) == ".bag"
    assert _topics(renamed) == ros1_bag.topics


def test_damaged_ros1_bag_without_its_suffix_is_still_recovered(ros1_bag: BagTruth,
                                                                tmp_path: Path) -> None:
    raw = ros1_bag.path.read_bytes()
    cut = tmp_path / "cut_leaf1"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    with open_bag(cut) as opened:
        assert opened.recovered_from is not None
        assert any(str(cut) in w and "damaged" in w for w in opened.warnings)
        assert sum(1 for _ in opened.reader.messages()) > 0  # type: ignore[attr-defined]


def test_sqlite_file_under_another_name_is_read_as_db3(tmp_path: Path) -> None:
    """An SQLite file that is no rosbag2 database is still opened as one (rosbags names the
    problem), not refused by its name."""
    import sqlite3

    path = tmp_path / "notes_leaf1.bag"
    with sqlite3.connect(path) as db:
        db.execute("create table t (x)")
    db.close()
    assert bag_storage(path) == ".db3"
    with pytest.raises(BagError) as err, open_bag(path):
        pass
    assert err.value.path == path and "ROS bag header" not in err.value.message

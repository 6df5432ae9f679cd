"""Opening bags: ROS 1, ROS 2 folder and bare .mcap, and clear errors for unusable files."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer

from contact_viewer.bag.msgdefs import AUDIO_DATA, AUDIO_MSGDEFS, typestore_with_audio
from contact_viewer.bag.open import check_path, check_room, open_bag, room_problem
from contact_viewer.errors import BagError, OutputError
from contact_viewer.synthetic import BagTruth


def _index_pos(path: Path) -> int:
    head = path.read_bytes()[:4096]
    at = head.index(b"index_pos=") + len(b"index_pos=")
    return int.from_bytes(head[at : at + 8], "little")


def _unindexed(src: Path, dst: Path) -> Path:
    """What a killed recorder leaves: index_pos = 0 and no index records."""
    data = bytearray(src.read_bytes()[: _index_pos(src)])
    for field in (b"index_pos=", b"conn_count=", b"chunk_count="):
        at = data.index(field, 0, 4096) + len(field)
        width = 8 if field == b"index_pos=" else 4
        data[at : at + width] = bytes(width)
    dst.write_bytes(bytes(data))
    return dst


def _count(reader: object) -> int:
    return sum(1 for _ in reader.messages())  # type: ignore[attr-defined]


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag"])
def test_open_intact_bags(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    with open_bag(truth.path) as opened:
        assert opened.warnings == [] and opened.recovered_from is None
        topics = {c.topic: c.msgtype for c in opened.reader.connections}  # type: ignore[attr-defined]
        assert topics == truth.topics


def test_open_bare_mcap_file(mcap_bag: BagTruth) -> None:
    (mcap,) = mcap_bag.path.glob("*.mcap")
    with open_bag(mcap) as opened:
        assert {c.topic for c in opened.reader.connections} == set(mcap_bag.topics)  # type: ignore[attr-defined]


def test_truncated_bag_is_recovered_with_a_warning(ros1_bag: BagTruth, tmp_path: Path) -> None:
    with open_bag(ros1_bag.path) as opened:
        total = _count(opened.reader)
    raw = ros1_bag.path.read_bytes()
    cut = tmp_path / "cut_leaf1.bag"
    cut.write_bytes(raw[: len(raw) * 2 // 3])

    with open_bag(cut) as opened:
        kept = _count(opened.reader)
        assert opened.recovered_from is not None and opened.recovered_from.exists()
        assert len(opened.warnings) == 1
        assert str(cut) in opened.warnings[0] and "damaged" in opened.warnings[0]
        tmp_copy = opened.recovered_from
    assert 0 < kept < total
    assert not tmp_copy.exists()  # the temporary copy goes away with the reader


def test_unindexed_bag_is_recovered_completely(ros1_bag: BagTruth, tmp_path: Path) -> None:
    with open_bag(ros1_bag.path) as opened:
        total = _count(opened.reader)
    killed = _unindexed(ros1_bag.path, tmp_path / "killed_leaf1.bag")
    with open_bag(killed) as opened:
        assert _count(opened.reader) == total
        assert "not indexed" in opened.warnings[0] and "nothing was lost" in opened.warnings[0]


def _temp_env(monkeypatch: pytest.MonkeyPatch, tmpdir: Path | None) -> None:
    """TMPDIR as a user sets it before starting a command (tempfile reads it afresh)."""
    for name in ("TMPDIR", "TEMP", "TMP"):
        monkeypatch.delenv(name, raising=False)
    if tmpdir is not None:
        monkeypatch.setenv("TMPDIR", str(tmpdir))
    monkeypatch.setattr(tempfile, "tempdir", None)


def test_the_recovered_copy_is_written_under_tmpdir(ros1_bag: BagTruth, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    killed = _unindexed(ros1_bag.path, tmp_path / "killed_leaf1.bag")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    _temp_env(monkeypatch, scratch)
    with open_bag(killed) as opened:
        assert opened.recovered_from is not None
        (folder,) = scratch.iterdir()  # the copy is there while the bag is read
        assert folder.name.startswith("cv-recover-") and opened.recovered_from.parent == folder
        assert opened.recovered_from.stat().st_size > 0
    assert list(scratch.iterdir()) == []


def test_without_tmpdir_the_copy_is_written_on_disk_in_var_tmp(
        ros1_bag: BagTruth, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Not /tmp, which is RAM (tmpfs) on many systems: /var/tmp, for large temporary files."""
    var_tmp = Path("/var/tmp")
    if not (var_tmp.is_dir() and os.access(var_tmp, os.W_OK | os.X_OK)):
        pytest.skip("no writable /var/tmp here")
    killed = _unindexed(ros1_bag.path, tmp_path / "killed_leaf1.bag")
    _temp_env(monkeypatch, None)
    with open_bag(killed) as opened:
        assert opened.recovered_from is not None
        assert opened.recovered_from.parent.parent == var_tmp
        assert opened.recovered_from.exists()
    assert not opened.recovered_from.exists()


def test_room_for_the_copy() -> None:
    assert room_problem(5_000_000, 5_000_000) is None
    assert room_problem(2_500_000_000, 300_000_000) == "2.5 GB needed, 300.0 MB free"


def test_no_room_for_the_copy_is_one_clear_error(tmp_path: Path) -> None:
    need = shutil.disk_usage(tmp_path).free + 10**12  # a terabyte more than is free
    with pytest.raises(OutputError) as err:
        check_room(tmp_path, need, Path("robot_trunk1.bag"))
    assert str(err.value).startswith(
        f"{tmp_path}: not enough free space for the recovered copy of the damaged bag "
        "robot_trunk1.bag: ")
    assert " GB needed, " in str(err.value) and " free; set TMPDIR to a folder with more room" \
        in str(err.value)
    check_room(tmp_path, 1, Path("robot_trunk1.bag"))  # room: no error


def test_missing_empty_and_wrong_suffix(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such file") as err:
        check_path(tmp_path / "gone.bag")
    assert err.value.path == tmp_path / "gone.bag" and err.value.exit_code == 2
    (tmp_path / "empty.bag").write_bytes(b"")
    with pytest.raises(BagError, match="empty"):
        check_path(tmp_path / "empty.bag")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(BagError, match=r"not a bag.*\.txt"):
        check_path(tmp_path / "notes.txt")
    (tmp_path / "folder").mkdir()
    with pytest.raises(BagError, match=r"not a ROS 2 bag folder.*no metadata\.yaml"):
        check_path(tmp_path / "folder")


@pytest.mark.parametrize(
    ("content", "problem"),
    [(b"hello, this is text\n", "not a bag"), (b"#ROSBAG V1.2\n" + bytes(100), "version 102")],
    ids=["text", "old-format"],
)
def test_not_a_bag(content: bytes, problem: str, tmp_path: Path) -> None:
    path = tmp_path / "x.bag"
    path.write_bytes(content)
    with pytest.raises(BagError) as err, open_bag(path):
        pass
    assert str(path) in str(err.value)
    assert problem in err.value.message


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [("x.mcap", b"hello, this is text\n" * 20, "not an MCAP header"),
     ("TAKE.MCAP", b"PK\x03\x04 a zip file" * 10, "a zip file, not a bag: unpack it first"),
     ("x.db3", b"hello, this is text\n" * 20, "not an SQLite database header")],
)
def test_not_a_ros2_storage_file(name: str, content: bytes, problem: str, tmp_path: Path) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(BagError) as err, open_bag(path):
        pass
    assert err.value.path == path and problem in err.value.message  # told by its content


def test_definition_error_told_by_the_storage_reader_not_its_text(tmp_path: Path) -> None:
    """A bag whose storage is intact but one of whose message definitions names an unknown
    type: rosbags' message ("Type ... is unknown") says nothing of definitions, yet it is one."""
    path = tmp_path / "unknown_field_type_leaf1.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/thing", "my_pkg/msg/Thing", md5sum="0" * 32,
                                     msgdef="uint8[] data\nnot_a_pkg/Missing other\n")
        writer.write(conn, 1_000, bytes(8))
    with pytest.raises(BagError, match="message definition in the bag is broken") as err, \
            open_bag(path):
        pass
    assert "not_a_pkg/msg/Missing" in err.value.message and err.value.path == path


def test_broken_message_definition(tmp_path: Path) -> None:
    store = typestore_with_audio(1)
    path = tmp_path / "badmd5_leaf1.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/audio", AUDIO_DATA, msgdef=AUDIO_MSGDEFS[AUDIO_DATA],
                                     md5sum="0" * 32)
        msg = store.types[AUDIO_DATA](data=np.zeros(64, np.uint8))
        writer.write(conn, 1_000, store.serialize_ros1(msg, AUDIO_DATA))
    with pytest.raises(BagError, match="message definition") as err, open_bag(path):
        pass
    assert err.value.path == path and "AudioData" in err.value.message

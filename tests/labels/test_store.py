"""Label file storage: paths, loading, and saving that never loses a file."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.errors import LabelFileError
from contact_viewer.labels.schema import SCHEMA_VERSION, LabelFile
from contact_viewer.labels.store import (
    backup_path,
    default_label_path,
    label_path,
    load_labels,
    save_labels,
)
from contact_viewer.segments.segment import Segment

MakeDoc = Callable[..., LabelFile]
FP: dict[str, object] = {"size": 1234567, "blake2b_sampled": "0123456789abcdef0123456789abcdef"}
OTHER: dict[str, object] = {"size": 7654321, "blake2b_sampled": "fedcba9876543210fedcba9876543210"}


def test_label_path_beside_a_ros1_bag(tmp_path: Path) -> None:
    bag = tmp_path / "letwig1.4.bag"
    bag.write_bytes(b"x")
    assert label_path(bag) == tmp_path / "letwig1.4.contact.json"


def test_label_path_beside_a_ros2_folder(tmp_path: Path) -> None:
    bag = tmp_path / "rosbag2_2024_05_01-10.00.00"
    bag.mkdir()
    (bag / "rosbag2_2024_05_01-10.00.00_0.mcap").write_bytes(b"x")
    assert label_path(bag) == tmp_path / "rosbag2_2024_05_01-10.00.00.contact.json"


def test_label_path_under_labels_dir(tmp_path: Path) -> None:
    bag = tmp_path / "data" / "run_leaf2.bag"
    assert label_path(bag, tmp_path / "labels") == tmp_path / "labels" / "run_leaf2.contact.json"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="needs POSIX permissions and a non-root user")
def test_default_label_path_falls_back_when_folder_is_read_only(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    bag = data / "run_leaf2.bag"
    bag.write_bytes(b"x")
    assert default_label_path(bag, tmp_path / "labels") == data / "run_leaf2.contact.json"
    data.chmod(0o555)
    try:
        assert default_label_path(bag, tmp_path / "labels") == (
            tmp_path / "labels" / "run_leaf2.contact.json")
    finally:
        data.chmod(0o755)


def test_default_label_path_uses_xdg_when_no_dir_given(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    # A folder that does not exist is not writable, so the fallback is used.
    bag = tmp_path / "missing" / "run_leaf2.bag"
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert default_label_path(bag) == (
        tmp_path / "xdg" / "contact-viewer" / "labels" / "run_leaf2.contact.json")


def test_missing_file_loads_as_none(tmp_path: Path) -> None:
    assert load_labels(tmp_path / "nope.contact.json", expected_fingerprint=FP) is None


def test_save_then_load_round_trip(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    doc = make_doc()
    save_labels(path, doc)
    assert load_labels(path, expected_fingerprint=FP) == doc
    assert not backup_path(path).exists()  # nothing to back up the first time
    assert [p.name for p in tmp_path.iterdir()] == ["run.contact.json"]  # no temp left


def test_save_creates_the_labels_folder(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "a" / "b" / "run.contact.json"
    save_labels(path, make_doc())
    assert path.exists()


def test_fingerprint_of_a_real_file_matches(tmp_path: Path, make_doc: MakeDoc) -> None:
    bag = tmp_path / "run_leaf.bag"
    bag.write_bytes(os.urandom(3 << 20))
    fp = fingerprint(bag).to_dict()
    path = label_path(bag)
    save_labels(path, make_doc(fingerprint=fp))
    assert load_labels(path, expected_fingerprint=fingerprint(bag).to_dict()) is not None
    with bag.open("ab") as f:
        f.write(b"re-indexed")
    with pytest.raises(LabelFileError, match="belongs to another bag"):
        load_labels(path, expected_fingerprint=fingerprint(bag).to_dict())


def test_backup_keeps_the_previous_version(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    first = make_doc()
    second = make_doc(segments=(Segment(0, 2, True, "leaf", "manual"),))
    third = make_doc(segments=(Segment(0, 3, True, "leaf", "manual"),))
    save_labels(path, first)
    save_labels(path, second)
    assert load_labels(backup_path(path), expected_fingerprint=FP) == first
    assert load_labels(path, expected_fingerprint=FP) == second
    save_labels(path, third)
    assert load_labels(backup_path(path), expected_fingerprint=FP) == second
    assert load_labels(path, expected_fingerprint=FP) == third
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "run.contact.json", "run.contact.json.bak"]


def test_saved_file_is_not_private(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    save_labels(path, make_doc())
    assert path.stat().st_mode & 0o777 == 0o644


def test_other_bag_is_refused_on_load(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    save_labels(path, make_doc(fingerprint=OTHER))
    with pytest.raises(LabelFileError) as info:
        load_labels(path, expected_fingerprint=FP)
    message = str(info.value)
    assert "belongs to another bag" in message
    assert "size 7654321" in message and str(OTHER["blake2b_sampled"]) in message
    assert str(path) in message
    assert load_labels(path, expected_fingerprint=None) is not None


def test_other_bags_file_is_not_overwritten(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    save_labels(path, make_doc(fingerprint=OTHER))
    before = path.read_bytes()
    with pytest.raises(LabelFileError, match=r"refusing to overwrite.*another bag"):
        save_labels(path, make_doc())
    assert path.read_bytes() == before


@pytest.mark.parametrize("damage", [
    b"{ not json",
    b"",
    b"\xff\xfe\x00garbage",
    b'{"schema_version": 1}',
])
def test_corrupt_file_is_reported_and_never_overwritten(tmp_path: Path, make_doc: MakeDoc,
                                                        damage: bytes) -> None:
    path = tmp_path / "run.contact.json"
    path.write_bytes(damage)
    with pytest.raises(LabelFileError) as info:
        load_labels(path, expected_fingerprint=FP)
    assert str(path) in str(info.value)
    with pytest.raises(LabelFileError, match="refusing to overwrite"):
        save_labels(path, make_doc())
    assert path.read_bytes() == damage
    assert not backup_path(path).exists()


def test_newer_schema_is_refused_and_kept(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    data = json.loads(make_doc().to_json())
    data["schema_version"] = SCHEMA_VERSION + 1
    path.write_text(json.dumps(data))
    with pytest.raises(LabelFileError, match=f"schema version {SCHEMA_VERSION + 1}"):
        load_labels(path, expected_fingerprint=FP)
    before = path.read_bytes()
    with pytest.raises(LabelFileError, match="refusing to overwrite"):
        save_labels(path, make_doc())
    assert path.read_bytes() == before


def test_truncated_file_is_refused(tmp_path: Path, make_doc: MakeDoc) -> None:
    path = tmp_path / "run.contact.json"
    path.write_text(make_doc().to_json()[:200])
    with pytest.raises(LabelFileError, match="not valid JSON"):
        load_labels(path, expected_fingerprint=FP)


def test_a_directory_in_the_way_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "run.contact.json"
    path.mkdir()
    with pytest.raises(LabelFileError, match="cannot be read"):
        load_labels(path, expected_fingerprint=FP)


# -- crash safety --------------------------------------------------------------------------

_CHILD = textwrap.dedent("""
    import sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[2])
    from conftest import build_doc
    from contact_viewer.labels.schema import Edit
    from contact_viewer.labels.store import save_labels
    from contact_viewer.segments.segment import Segment

    history = tuple(Edit("split", {"t": i * 0.001}, "ana", "2025-05-01T10:00:00.000Z")
                    for i in range(int(sys.argv[3])))
    docs = [build_doc(history=history, segments=(Segment(0, 1 + k, True, "leaf", "manual"),))
            for k in range(2)]
    print("ready", flush=True)
    while True:
        for doc in docs:
            save_labels(Path(sys.argv[1]), doc)
            print("saved", flush=True)
""")


def test_sigkill_during_save_never_loses_the_file(tmp_path: Path, make_doc: MakeDoc) -> None:
    """A writer killed at random moments (while checking the old file, while streaming the
    new one, around the renames) always leaves a complete, loadable label file and backup."""
    path = tmp_path / "run.contact.json"
    initial = make_doc()
    save_labels(path, initial)
    allowed_ends = {1.0, 2.0, initial.segments[-1].end_s}
    min_trials = int(os.environ.get("CONTACT_VIEWER_CRASH_TRIALS", "10"))
    rng = random.Random(1234)
    saves_seen = killed_mid_write = trials = 0
    # Keep going (up to 5x) until at least one kill landed while the temp file was being
    # written, the moment a non-atomic save would lose the file.
    while trials < min_trials or (not killed_mid_write and trials < 5 * min_trials):
        trials += 1
        child = subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(path), str(Path(__file__).parent), "8000"],
            stdout=subprocess.PIPE, text=True,
        )
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        # One save of this document takes ~0.1-0.3 s; sleep across a few cycles so the kill
        # lands in every phase of save_labels over the trials.
        time.sleep(rng.uniform(0.0, 0.5))
        child.send_signal(signal.SIGKILL)
        out, _ = child.communicate()
        saves_seen += out.count("saved")
        doc = load_labels(path, expected_fingerprint=FP)
        assert doc is not None
        assert doc.segments[-1].end_s in allowed_ends
        if backup_path(path).exists():
            assert load_labels(backup_path(path), expected_fingerprint=FP) is not None
        strays = list(tmp_path.glob(".*.tmp"))
        killed_mid_write += bool(strays)
        for stray in strays:
            stray.unlink()
    # The test only means something if the child really was saving when it was killed.
    assert saves_seen > 0
    assert killed_mid_write > 0

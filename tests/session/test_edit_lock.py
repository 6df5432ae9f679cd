"""``session.edit_lock``: one editor a label file. A lock held by a live process is seen and
named; a dead holder's lock is free again (the kernel released it). The commands that write
label files refuse one that an editor holds: tests/cli/test_tune.py, tests/annotate,
tests/commands/test_segment.py, tests/commands/test_labels_io.py."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from lock_holder import lock_held_elsewhere

from contact_viewer.errors import LabelFileError
from contact_viewer.session.edit_lock import EditLock, lock_holder, lock_path, take_edit_lock


def test_a_held_lock_is_named_and_a_dead_holders_lock_is_free(tmp_path: Path) -> None:
    path = tmp_path / "labels" / "a_leaf1.contact.json"
    with lock_held_elsewhere(path, "annotate, page on port 8123") as pid:
        mine = EditLock(path, "tune")
        holder = mine.acquire()
        assert holder is not None and not mine.held
        assert holder.pid == pid and "annotate, page on port 8123" in holder.describe()
        with pytest.raises(LabelFileError, match=rf"{path}: being edited by process {pid}"):
            take_edit_lock(path, "tune")
    # Killed with its lock file left behind: the file is there, the lock is not held.
    assert lock_path(path).exists()
    with take_edit_lock(path, "tune") as lock:
        assert lock.held and lock.holder().pid == os.getpid()
        # The same lock is exclusive within one process too (a second open file).
        assert EditLock(path).acquire() is not None
    assert not lock_path(path).exists()


def test_a_lock_is_released_when_its_process_dies_without_releasing(tmp_path: Path) -> None:
    path = tmp_path / "b_twig1.contact.json"
    code = ("import os, sys; from pathlib import Path; "
            "from contact_viewer.session.edit_lock import EditLock; "
            "assert EditLock(Path(sys.argv[1])).acquire() is None; os._exit(0)")
    subprocess.run([sys.executable, "-c", code, str(path)], check=True, timeout=60)
    assert EditLock(path).acquire() is None


def test_a_lock_file_that_cannot_be_made_is_a_label_file_error(tmp_path: Path) -> None:
    """A labels folder that cannot hold the lock file (here a plain file stands where the
    folder should be; a read-only folder is the same to a user) is one message naming it."""
    folder = tmp_path / "labels"
    folder.write_text("not a folder")
    with pytest.raises(LabelFileError, match=rf"{folder}: cannot make the lock file"):
        take_edit_lock(folder / "c_trunk1.contact.json", "tune")


def test_lock_holder_probes_without_taking_or_making_anything(tmp_path: Path) -> None:
    label = tmp_path / "x.contact.json"
    assert lock_holder(label) is None and not lock_path(label).exists()
    with lock_held_elsewhere(label, "annotate, page on port 9") as pid:
        holder = lock_holder(label)
        assert holder is not None and holder.pid == pid and "port 9" in holder.describe()
    assert lock_holder(label) is None
    with EditLock(label) as mine:
        assert mine.acquire() is None
        holder = lock_holder(label)  # this process's own lock, reported as its own
        assert holder is not None and holder.pid == os.getpid()

"""One editor a label file: a lock file beside it, held with ``flock`` while an editor runs.

``annotate`` and ``tune`` take the lock before they write anything. A second ``annotate`` of
the same bag finds it held and opens read-only, naming who holds it; a ``tune`` finding it
held stops with a message naming the holder (a terminal editor has no read-only mode).
The kernel releases a ``flock`` when its process ends, however it ends, so a crashed editor
leaves no stale lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from contact_viewer.errors import LabelFileError


def lock_path(label_path: Path) -> Path:
    """The lock file of ``label_path``: ``NAME.lock`` beside it."""
    return label_path.with_name(label_path.name + ".lock")


@dataclass(frozen=True)
class Holder:
    """Who holds a lock: process id, host and what it said when it took the lock."""

    pid: int | None
    host: str
    what: str

    def describe(self) -> str:
        pid = f"process {self.pid}" if self.pid is not None else "another process"
        return f"{pid} on {self.host}" + (f" ({self.what})" if self.what else "")


class EditLock:
    """The lock of one label file (a context manager: leaving it releases the lock).

    Args:
        label_path: the label file (it need not exist yet).
        what: a few words for the holder's record (``annotate at http://...``).
    """

    def __init__(self, label_path: Path, what: str = "") -> None:
        self.path = lock_path(Path(label_path))
        self.what = what
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> Holder | None:
        """Take the lock: None once taken, else who holds it (the lock is not taken).

        Raises:
            LabelFileError: the lock file cannot be made (a read-only labels folder).
        """
        for _ in range(20):
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:
                raise LabelFileError(f"cannot make the lock file {self.path.name} beside the "
                                     f"label file: {err.strerror or err} (--labels-dir "
                                     "names a folder to keep label files in)",
                                     path=self.path.parent) from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                return self.holder()
            try:
                same = self.path.stat().st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # released and removed between our open and our flock: again
                os.close(fd)
                time.sleep(0.01)
                continue
            record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                 "what": self.what}).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, record, 0)
            self._fd = fd
            return None
        return self.holder()

    def holder(self) -> Holder:
        """Who the lock file says holds it."""
        try:
            data = json.loads(self.path.read_text(encoding="utf-8") or "{}")
        except (OSError, ValueError):
            data = {}
        pid = data.get("pid")
        return Holder(pid if isinstance(pid, int) else None, str(data.get("host", "?")),
                      str(data.get("what", "")))

    def release(self) -> None:
        """Remove the lock file and release the lock (nothing when not held)."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> EditLock:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def lock_holder(label_path: Path) -> Holder | None:
    """Who holds ``label_path``'s lock now, or None; creates nothing and takes nothing (a
    shared ``flock`` probe of an existing lock file), so listing many bags is cheap."""
    path = lock_path(Path(label_path))
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return EditLock(label_path).holder()
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def take_edit_lock(label_path: Path, what: str) -> EditLock:
    """The edit lock of ``label_path``, taken (``what``: the holder's words for others).

    Raises:
        LabelFileError: another editor holds it; the message names the file and the holder.
    """
    lock = EditLock(label_path, what=what)
    holder = lock.acquire()
    if holder is not None:
        raise LabelFileError(f"{label_path}: being edited by {holder.describe()}; close that "
                             "editor first (two editors of one label file would overwrite "
                             "each other's changes)")
    return lock

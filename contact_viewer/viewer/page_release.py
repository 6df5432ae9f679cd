"""Keeps an .rrd that Rerun's file sink writes out of the page cache while it grows.

Every byte written to a file first lands in the page cache, in memory the kernel must find
free. An hour's recording is 4.6 GB; left cached, it takes that much memory from everything
else (the bag itself, 4.9 GB, among it), and finding that much free memory is not free:
on this project's 2-core machines, writing 4.6 GB from Python in 64 MiB pieces took 16 s of
system time (two runs) when the pages were left cached, 2.0 and 2.4 s when the pieces
written were released every 256 MiB, and it was most of a 60-min ``view --save``'s system
time (its file writer thread: 9.6 s of kernel time in one profiled run).

:class:`PageRelease` watches the file from a thread of its own (the file sink's thread and
file are Rerun's) and, each time the file has grown by ``every_bytes``, tells the kernel its
cached pages are not needed (``posix_fadvise(POSIX_FADV_DONTNEED)``: the pages already
written to disk are dropped, the writing of the rest is started). The file's content is
unaffected. A file smaller than ``every_bytes`` is never touched. Where ``posix_fadvise`` is
missing (not POSIX), nothing is done.
"""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path

#: The file grows by this much between two releases of its pages.
RELEASE_EVERY_BYTES = 256 << 20
#: Seconds between two looks at the file's size.
POLL_S = 0.2


class PageRelease:
    """Releases the cached pages of ``path`` each time it has grown by ``every_bytes``
    (default :data:`RELEASE_EVERY_BYTES`, its size looked at every :data:`POLL_S`; see the
    module), until :meth:`close` (a last release of the whole file, once past
    ``every_bytes``). ``releases``: how many were made."""

    def __init__(self, path: Path, *, every_bytes: int | None = None,
                 poll_s: float | None = None) -> None:
        self.path = Path(path)
        self.every_bytes = RELEASE_EVERY_BYTES if every_bytes is None else every_bytes
        self.poll_s = POLL_S if poll_s is None else poll_s
        self.releases = 0
        self._released_at = 0  # the file's size at the last release
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if hasattr(os, "posix_fadvise"):
            self._thread = threading.Thread(target=self._watch, name="page-release",
                                            daemon=True)
            self._thread.start()

    def _watch(self) -> None:
        while not self._stop.wait(self.poll_s):
            self.release(at_least=self.every_bytes)

    def release(self, *, at_least: int = 0) -> bool:
        """Release the file's cached pages now if it has grown by ``at_least`` bytes since
        the last release; whether it did. A file that is gone or unreadable is left alone."""
        try:
            size = self.path.stat().st_size
            if size - self._released_at < at_least or size == 0:
                return False
            fd = os.open(self.path, os.O_RDONLY)
        except OSError:
            return False
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        except OSError:
            return False
        finally:
            os.close(fd)
        self._released_at = size
        self.releases += 1
        return True

    def close(self) -> None:
        """Stop watching; release the whole file once more (pages still being written at
        the last release stayed cached) if it ever grew past ``every_bytes``."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join()
        self._thread = None
        with contextlib.suppress(OSError):
            if self.path.stat().st_size >= self.every_bytes:
                self.release()

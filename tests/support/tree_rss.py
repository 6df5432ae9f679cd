"""Resident memory of a process and all its descendants (a viewer or gRPC server it started
included), sampled in a background thread with psutil.

    with TreeRss(pid) as rss:      # or TreeRss() for this process
        ...
    print(rss.peak_mb, rss.last_mb)

RSS counts shared pages once per process, so the sum over a tree can exceed what the tree
takes from the machine; it is what each process holds resident, as ``top`` shows it.
"""

from __future__ import annotations

import os
import threading
from types import TracebackType

import psutil


def tree_rss_bytes(pid: int) -> int:
    """Sum of RSS over ``pid`` and its descendants, bytes (processes gone meanwhile: 0)."""
    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for proc in procs:
        try:
            total += int(proc.memory_info().rss)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return total


class TreeRss:
    """Samples :func:`tree_rss_bytes` every ``interval_s`` seconds until stopped.

    Attributes:
        peak_mb: the largest sum seen, MB (10^6 bytes).
        last_mb: the last sum seen, MB.
    """

    def __init__(self, pid: int | None = None, interval_s: float = 0.2) -> None:
        self.pid = os.getpid() if pid is None else pid
        self.interval_s = interval_s
        self.peak_mb = 0.0
        self.last_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="tree-rss")

    def _sample(self) -> None:
        mb = tree_rss_bytes(self.pid) / 1e6
        if mb > 0:
            self.last_mb = mb
            self.peak_mb = max(self.peak_mb, mb)

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            self._sample()

    def start(self) -> TreeRss:
        self._sample()
        self._thread.start()
        return self

    def stop(self) -> TreeRss:
        """The last sample, and no more (again: nothing)."""
        if self._stop.is_set():
            return self
        self._sample()
        self._stop.set()
        self._thread.join(timeout=5.0)
        return self

    def __enter__(self) -> TreeRss:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()

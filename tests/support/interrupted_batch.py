"""Ctrl-C to a running ``contact-viewer segment`` over many bags, as a terminal user sends it.

Shared by the batch tests of the local pool and of the Dask executor.

Why it is built this way: with 40 copies of an 8 s bag the workers once had ~1 s of work left
when "[2/" appeared; the parent reports results as it drains them, so a stall of the parent
or of the big pytest process let every bag finish before the signal was sent (the child then
exited 0 having done all 40, in 2 of 3 full-suite runs). Hard links of one bag cost no disk,
so there can be enough of them that tens of seconds of work remain at the signal; a child
that finished first is reported as such, not as a wrong exit status.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import psutil

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.labels.store import load_labels


@dataclass(frozen=True)
class Interrupted:
    """What the interrupted batch left.

    Attributes:
        code: the command's exit status.
        log: what it wrote on stderr.
        folder: the folder of bags (and the label files written).
        workers: its child processes alive when the signal was sent.
    """

    code: int
    log: str
    folder: Path
    workers: list[psutil.Process]

    def check_label_files(self, n_bags: int) -> None:
        """Some bags were done, not all, and every label file written is whole and valid."""
        written = list(self.folder.glob("*.contact.json"))
        assert 2 <= len(written) < n_bags, len(written)
        fp = fingerprint(next(self.folder.glob("*.bag"))).to_dict()
        for path in written:
            assert load_labels(path, expected_fingerprint=fp) is not None


def interrupt_segment(source: Path, folder: Path, n_bags: int, *options: str,
                      timeout_s: float = 60.0) -> Interrupted:
    """Link ``source`` ``n_bags`` times into ``folder``, run ``segment folder *options``,
    send SIGINT once two bags are reported, and wait for the command to end."""
    folder.mkdir()
    for i in range(n_bags):
        os.link(source, folder / f"copy{i:03d}_{source.name}")
    log = folder.parent / f"{folder.name}.stderr.txt"
    # The child must see Ctrl-C as a terminal user's shell delivers it (default action, so
    # Python raises KeyboardInterrupt). Only an *ignored* SIGINT is inherited across exec, so
    # a Python handler here guarantees that, whatever the runner that started pytest set.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with log.open("w") as err:
            proc = subprocess.Popen(
                [sys.executable, "-m", "contact_viewer", "segment", str(folder), *options],
                stdout=subprocess.DEVNULL, stderr=err, env={**os.environ})
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        deadline = time.monotonic() + 120
        while "segment [2/" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "segment [2/" in log.read_text(), log.read_text()
        assert proc.poll() is None, "the batch finished before the signal could be sent"
        workers = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
    return Interrupted(code, log.read_text(), folder, workers)

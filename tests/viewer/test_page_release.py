"""An .rrd being saved is kept out of the page cache (``viewer.page_release``): its pages
counted with the kernel's own ``mincore`` on a mapping of the file."""

from __future__ import annotations

import ctypes
import mmap
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from contact_viewer.viewer import page_release
from contact_viewer.viewer.page_release import PageRelease
from contact_viewer.viewer.sinks import Output, Sinks

MIB = 1 << 20
pytestmark = pytest.mark.skipif(not hasattr(os, "posix_fadvise"), reason="POSIX only")


def cached_pages(path: Path) -> int:
    """Pages of ``path`` in the page cache (``mincore`` of a private mapping: its pages are
    the file's until written to, and nothing is written)."""
    libc = ctypes.CDLL(None, use_errno=True)
    page = mmap.PAGESIZE
    with path.open("rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_COPY) as mm:
        n = (len(mm) + page - 1) // page
        vec = (ctypes.c_ubyte * n)()
        address = ctypes.addressof(ctypes.c_char.from_buffer(mm))
        if libc.mincore(ctypes.c_void_p(address), ctypes.c_size_t(len(mm)), vec) != 0:
            raise OSError(ctypes.get_errno(), "mincore")
        resident = sum(b & 1 for b in vec)
        del address  # the buffer export must end before the mapping closes
    return resident


def _write(path: Path, mib: int) -> None:
    with path.open("ab") as f:
        for _ in range(mib):
            f.write(os.urandom(MIB))
        f.flush()
        os.fsync(f.fileno())  # written back: what a release drops


def test_a_release_drops_the_written_pages_and_keeps_the_content(tmp_path: Path) -> None:
    path = tmp_path / "grows.rrd"
    _write(path, 4)
    content = path.read_bytes()
    pages = PageRelease(path, every_bytes=1 << 40, poll_s=60.0)  # its thread never acts
    try:
        assert cached_pages(path) >= 4 * MIB // mmap.PAGESIZE - 1  # just read
        assert not pages.release(at_least=4 * MIB + 1)
        assert pages.release(at_least=4 * MIB) and pages.releases == 1
        assert cached_pages(path) == 0
        assert not pages.release(at_least=1)  # it has not grown since
        assert path.read_bytes() == content
    finally:
        pages.close()
    assert pages.releases == 1  # under its step: nothing at close
    assert cached_pages(path) > 0  # read again just above


def test_the_thread_releases_a_growing_file_only_past_its_step(tmp_path: Path) -> None:
    path = tmp_path / "grows.rrd"
    pages = PageRelease(path, every_bytes=3 * MIB, poll_s=0.01)
    try:
        _write(path, 1)  # under the step: left cached
        time.sleep(0.2)
        assert pages.releases == 0 and cached_pages(path) > 0
        writer = threading.Thread(target=_write, args=(path, 4))
        writer.start()
        writer.join()
        deadline = time.monotonic() + 10.0
        while pages.releases == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert pages.releases >= 1
    finally:
        pages.close()
    assert cached_pages(path) == 0  # the last release, at close
    assert path.stat().st_size == 5 * MIB


def test_a_file_that_is_gone_is_left_alone(tmp_path: Path) -> None:
    pages = PageRelease(tmp_path / "never.rrd", every_bytes=1, poll_s=0.01)
    time.sleep(0.05)
    pages.close()
    assert pages.releases == 0


def test_sinks_release_the_rrd_they_saved(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The view's sinks: a recording saved past the step has its pages released, and the
    .rrd still reads back whole."""
    monkeypatch.setattr(page_release, "RELEASE_EVERY_BYTES", MIB)
    monkeypatch.setattr(page_release, "POLL_S", 0.01)
    target = tmp_path / "bag.rrd"
    sinks = Sinks(Output(mode="save", save_path=target), 1)
    rng = np.random.default_rng(3)
    try:
        rec = sinks.open(tmp_path / "bag.bag", "0123456789abcdef", None)
        for i in range(8):
            rec.set_time("bag_seconds", duration=float(i))
            rec.log("noise", rr.Tensor(rng.integers(0, 255, (512, 1024), np.uint8)))
        rec.flush()
        rec.disconnect()  # the file finished (its footer written)
        with target.open("rb") as f:
            os.fsync(f.fileno())
    finally:
        sinks.close()
    assert target.stat().st_size > 4 * MIB
    assert cached_pages(target) == 0
    store = RrdReader(target).stream().collect()
    assert store.reader(index="bag_seconds", contents="/noise").to_arrow_table().num_rows == 8

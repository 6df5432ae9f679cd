"""viewer.flushing: a flush once each ``every_bytes`` sent, counted on a real recording."""

from __future__ import annotations

from pathlib import Path

import pytest
import rerun as rr
from counting_recording import CountingFlushes

from blueprints import paths
from contact_viewer.viewer import flushing


def test_a_flusher_flushes_once_each_every_bytes(tmp_path: Path) -> None:
    rec = CountingFlushes(paths.APP_ID, recording_id="flusher")
    rec.save(str(tmp_path / "flusher.rrd"))
    flusher = flushing.Flusher(rec, 100)
    for nbytes in (60, 39, 1, 250, 99, 1):  # flushes at 100, 350 and 100 more
        flusher.sent(nbytes)
    assert rec.flushes == flusher.flushes == 3
    rec.disconnect()


def test_its_default_is_read_when_it_is_made(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(flushing, "FLUSH_BYTES", 7)
    assert flushing.Flusher(rr.RecordingStream(paths.APP_ID)).every_bytes == 7
    flushing.release_freed()  # glibc's malloc_trim, or nothing: never an error

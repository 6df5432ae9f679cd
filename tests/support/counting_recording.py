"""A real Rerun recording that counts its flushes (for the tests of what flushes it)."""

from __future__ import annotations

import rerun as rr


class CountingFlushes(rr.RecordingStream):
    """``rr.RecordingStream`` with :attr:`flushes`: how many times it was flushed."""

    flushes = 0

    def flush(self, *, timeout_sec: float = 1e38) -> None:
        self.flushes += 1
        super().flush(timeout_sec=timeout_sec)

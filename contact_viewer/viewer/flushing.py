"""Keeping what a recording has been sent from piling up in memory: a flush every so many
bytes sent (:class:`Flusher`), and the heap's freed pages handed back (:func:`release_freed`).
"""

from __future__ import annotations

import contextlib
import ctypes

import rerun as rr

#: Bytes of columns sent into a recording between two flushes, for what is logged after the
#: bag is read (force, the mel's cursor windows): Rerun's sinks queue without a bound.
#: With 32 MiB (and the mel's cache at 64 MiB) the 60-min view peaked at 570-585 MiB; with
#: 16 MiB (and 32 MiB) at 528-531 MiB, and took 1.10x the time (whole process, 4 pairs).
FLUSH_BYTES = 16 << 20


class Flusher:
    """Flushes a recording once ``every_bytes`` have been sent into it since its last flush
    (:meth:`sent`), and hands the heap's freed pages back (:func:`release_freed`).

    Rerun's sinks queue without a bound and a flush waits until they have taken what was
    sent. Without one, whatever is logged faster than the file sink writes it waits in memory:
    on the 60-min bag, the force (900,000 samples in 4 series and their times) and the mel's
    cursor windows (400 MB); flushing them too took ``view --save``'s peak RSS from 644 MiB
    to 551-564 MiB (single runs).
    """

    def __init__(self, rec: rr.RecordingStream, every_bytes: int | None = None) -> None:
        self.rec = rec
        self.every_bytes = FLUSH_BYTES if every_bytes is None else every_bytes
        self.flushes = 0
        self._unflushed = 0

    def sent(self, nbytes: int) -> None:
        """Count ``nbytes`` sent; flush once ``every_bytes`` are."""
        self._unflushed += nbytes
        if self._unflushed >= self.every_bytes:
            self.rec.flush()
            self.flushes += 1
            self._unflushed = 0
            release_freed()  # the buffers the sink has let go of


def release_freed() -> None:
    """Hand the heap's freed pages back to the system (glibc's ``malloc_trim``; nothing
    elsewhere), so a large allocation that follows does not stack on memory the process no
    longer uses (about 90 MB after reading and analysing a 60-min bag)."""
    with contextlib.suppress(OSError, AttributeError):  # not glibc: nothing to do
        ctypes.CDLL(None).malloc_trim(0)

"""Another editor of a label file: a separate process holding its edit lock (as a running
``tune`` or ``annotate`` does) until the block ends, then killed (the kernel releases it)."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

_HOLD = ("import sys, time; from pathlib import Path; "
         "from contact_viewer.session.edit_lock import EditLock; "
         "lock = EditLock(Path(sys.argv[1]), sys.argv[2]); "
         "assert lock.acquire() is None; print('held', flush=True); time.sleep(120)")


@contextlib.contextmanager
def lock_held_elsewhere(label_path: Path, what: str = "annotate, page on port 8123"
                        ) -> Iterator[int]:
    """While inside, another process holds ``label_path``'s edit lock; yields its pid."""
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(label_path), what],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        yield holder.pid
    finally:
        holder.kill()
        holder.wait(timeout=10)

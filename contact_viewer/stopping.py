"""Stop signals: SIGINT (Ctrl-C) and SIGTERM end every command within seconds, in any phase.

``contact_viewer.cli.main`` runs every command inside :func:`handling`. While it is active:

* The first SIGINT or SIGTERM raises :class:`Stopped` in the main thread (at the end of a
  :func:`deferred` block, when it came inside one). It is a
  ``KeyboardInterrupt``, so not an ``Exception``: the ``except Exception`` of a library (Rerun's
  logging calls turn exceptions into warnings; a viewer poll that treats any error as "not
  reachable") lets it through, and the code that handles Ctrl-C (servers and viewers
  stopped, worker processes terminated, the edit lock released) handles SIGTERM too.
* A watchdog thread, woken by the signal itself (``signal.set_wakeup_fd``: also while the
  main thread is inside a native call that does not come back to Python), first wakes the
  main thread (:data:`WAKE_SIGNAL`: the signal may have reached another thread), then ends the process
  :data:`GRACE_S` seconds after the signal if it still runs, and at once on a second signal:
  it runs the deadline hooks (:func:`on_deadline`: the viewer processes and worker pools
  started are killed), says so in one line on stderr and exits with the signal's status.
  Label files survive that too: every write is a rename of a complete file
  (``fsio.atomic_write_*``), and the kernel releases the edit lock's ``flock``.

Exit status after a stop: 128 + the signal (:func:`exit_status`): 130 after SIGINT, 143
after SIGTERM. A SIGINT ignored when the command started (``nohup``, a background job) stays
ignored. Times are seconds.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from types import FrameType

#: Seconds from the first signal to the end of a process that has not stopped by itself.
GRACE_S = 3.5

#: The signals that stop a command, and the word for each.
STOP_SIGNALS: dict[int, str] = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}
#: Sent by the watchdog to the main thread after a stop signal (a no-op handler is set for
#: it): the kernel may deliver a signal sent to the process to any of its threads, and a
#: main thread asleep in a system call (``time.sleep``) is then not woken to run the stop's
#: handler. None where the platform has no such signal.
WAKE_SIGNAL: int | None = getattr(signal, "SIGURG", None)


class Stopped(KeyboardInterrupt):
    """A stop signal arrived (raised in the main thread by :func:`handling`'s handler).

    Attributes:
        signum: the signal (``signal.SIGINT`` or ``signal.SIGTERM``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


_received: int | None = None
_hooks: list[Callable[[], None]] = []
_deferring = 0
_pending: int | None = None


def received() -> int | None:
    """The stop signal received while :func:`handling` was active, or None."""
    return _received


def exit_status() -> int:
    """The exit status of a stopped command: 128 + the signal (130 with no signal recorded:
    a ``KeyboardInterrupt`` raised some other way)."""
    return 128 + (_received or signal.SIGINT)


def reason() -> str:
    """``"terminated"`` after SIGTERM, else ``"interrupted"``."""
    return STOP_SIGNALS[_received or signal.SIGINT]


@contextlib.contextmanager
def on_deadline(hook: Callable[[], None]) -> Iterator[None]:
    """While inside, the watchdog runs ``hook`` before it ends the process (it must not
    block: kill, do not wait)."""
    _hooks.append(hook)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            _hooks.remove(hook)


def add_deadline_hook(hook: Callable[[], None]) -> None:
    """Run ``hook`` before the watchdog ends any process (for registries kept for the whole
    process, e.g. the viewer processes started)."""
    _hooks.append(hook)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """While inside, a stop signal is held back and raised on leaving: for a step that must
    not be cut in two, such as starting a child process and taking note of it (a
    ``subprocess.Popen`` interrupted after the fork leaves a process nobody knows of). The
    watchdog's deadline still runs from the signal."""
    global _deferring, _pending
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if _deferring == 0 and _pending is not None:
            signum, _pending = _pending, None
            raise Stopped(signum)


def _raise_stopped(signum: int, frame: FrameType | None) -> None:
    global _received, _pending
    if _received is not None:
        return  # the first one is being handled; the watchdog ends the process now
    _received = signum
    # An object whose __init__ the signal cut short may fail in its __del__ (Rerun's
    # RecordingStream does); that is the stop's doing, not a fault to print a traceback for.
    sys.unraisablehook = _ignore_unraisable
    if _deferring:
        _pending = signum
        return
    raise Stopped(signum)


def _ignore_unraisable(unraisable: sys.UnraisableHookArgs) -> None:
    return None


def _end(signum: int, why: str) -> None:
    for hook in list(_hooks):
        with contextlib.suppress(Exception):
            hook()
    name = signal.Signals(signum).name
    with contextlib.suppress(OSError):
        os.write(2, f"contact-viewer: {why} after {name}: ended now (label files are written "
                    "whole or not at all)\n".encode())
    os._exit(128 + signum)


def _wake(signum: int, frame: FrameType | None) -> None:
    return None  # its work is done: the main thread's system call was interrupted


def _watch(read_fd: int, main_ident: int | None) -> None:
    first: int | None = None
    deadline: float | None = None
    while True:
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select([read_fd], [], [], timeout)
        if not ready:
            assert first is not None
            _end(first, f"still running {GRACE_S:g} s")
        data = os.read(read_fd, 64)
        if not data:  # handling() ended without a stop
            os.close(read_fd)
            return
        for signum in data:
            if signum not in STOP_SIGNALS:
                continue
            if first is not None:
                _end(first, f"another {signal.Signals(signum).name}")
            first, deadline = signum, time.monotonic() + GRACE_S
            if WAKE_SIGNAL is not None and main_ident is not None:
                with contextlib.suppress(OSError, ValueError):
                    signal.pthread_kill(main_ident, WAKE_SIGNAL)  # see WAKE_SIGNAL


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """Stop signals raise :class:`Stopped`, with the watchdog behind them (see the module).

    Outside the main thread (where no handler can be set) it does nothing. On leaving, the
    previous handlers come back; after a stop the watchdog stays armed, so a process whose
    exit hangs (a thread that does not end) still ends, and exceptions raised in ``__del__``
    of objects the stop cut short stay unprinted.
    """
    global _received, _pending
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received = _pending = None
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(read_fd, threading.main_thread().ident),
                     name="stop-watchdog", daemon=True).start()
    previous = {}
    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, _raise_stopped)
    if WAKE_SIGNAL is not None:
        previous[WAKE_SIGNAL] = signal.signal(WAKE_SIGNAL, _wake)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        signal.set_wakeup_fd(previous_fd)
        if _received is None:
            os.close(write_fd)  # the watchdog reads the end and leaves

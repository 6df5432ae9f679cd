"""Commands stopped by SIGTERM or Ctrl-C at a point of their start-up, as a user stops them.

:func:`stop_runs` starts ``contact-viewer ...`` processes side by side (each with its own
label folder and ports), sends each its signal when its output reaches the point asked
(:class:`Point`: a line printed, then a delay), and watches the process *and every process
it started* (each run's children carry a tag in their environment, so a viewer server
re-parented after its parent died is still found) for :data:`STOP_WITHIN_S` seconds.

Ctrl-C is sent as a terminal user's shell delivers it: the child is started with SIGINT at
its default action (an ignored SIGINT would be inherited, whatever the runner that started
pytest set).
"""

from __future__ import annotations

import contextlib
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import psutil

#: Seconds from the signal within which the command and all its processes must be gone.
STOP_WITHIN_S = 5.0
#: The environment variable that tags every process of one run.
TAG = "CONTACT_VIEWER_STOP_TEST"
#: The exit status each signal must give (128 + the signal).
STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


@dataclass(frozen=True)
class Point:
    """When to send the signal: ``delay_s`` seconds after the first line matching ``after``
    (a regular expression; None: once the command has started a process of its own, e.g. a
    viewer server), and only if no line matching ``not_yet`` came before (else the run
    missed its phase, which fails the test rather than testing another phase)."""

    after: str | None
    delay_s: float = 0.0
    not_yet: str | None = None


@dataclass
class Run:
    """One process to start and stop."""

    args: list[str]
    sig: int
    point: Point
    env: dict[str, str]
    cwd: Path  # not the checkout: ``python -m`` would import the package from there
    stdin: int | None = None
    tag: str = field(default_factory=lambda: uuid.uuid4().hex)
    lines: list[str] = field(default_factory=list)
    proc: subprocess.Popen[str] | None = None
    _queue: queue.Queue[str | None] = field(default_factory=queue.Queue)


@dataclass(frozen=True)
class Stopped:
    """What became of one run.

    Attributes:
        sig: the signal sent (None: the point was never reached).
        code: the exit status (None: still running :data:`STOP_WITHIN_S` after the signal).
        seconds: from the signal to the end of the last of its processes.
        before: the lines printed before the signal.
        lines: every line printed.
        survivors: ``pid name`` of its processes alive :data:`STOP_WITHIN_S` after the signal.
        why: why no signal was sent (the point missed), else "".
    """

    sig: int | None
    code: int | None
    seconds: float
    before: list[str]
    lines: list[str]
    survivors: list[str]
    why: str = ""

    def check(self, expected: int | None = None) -> None:
        """The signal was sent at its point, every process was gone within
        :data:`STOP_WITHIN_S` seconds, the status is ``expected`` (None: 128 + the signal),
        no traceback and no warning of Rerun's that swallowed the signal."""
        text = "\n".join(self.lines)
        assert self.sig is not None, f"{self.why}; output:\n{text}"
        name = signal.Signals(self.sig).name
        assert self.code is not None and not self.survivors, (
            f"still running {STOP_WITHIN_S} s after {name}: {self.survivors}; output:\n{text}")
        want = STATUS[self.sig] if expected is None else expected
        assert self.code == want, f"exit {self.code} after {name}; output:\n{text}"
        assert "Traceback" not in text and "RerunWarning" not in text, text


def _pump(run: Run) -> None:
    assert run.proc is not None and run.proc.stdout is not None
    for line in run.proc.stdout:
        run._queue.put(line.rstrip("\n"))
    run._queue.put(None)


def _drain(run: Run) -> bool:
    """Move new lines into ``run.lines``; False once the output ended."""
    while True:
        try:
            line = run._queue.get_nowait()
        except queue.Empty:
            return True
        if line is None:
            return False
        run.lines.append(line)


def _tagged(tag: str) -> list[psutil.Process]:
    found = []
    for p in psutil.process_iter(["environ", "status"]):
        env = p.info.get("environ") or {}
        if env.get(TAG) == tag and p.info.get("status") != psutil.STATUS_ZOMBIE:
            found.append(p)
    return found


def _has_child(pid: int) -> bool:
    try:
        return bool(psutil.Process(pid).children())
    except psutil.Error:
        return False


def _start(run: Run) -> None:
    # Started from the main thread with SIGINT at Python's default handler, so the child
    # gets SIGINT's default action (a Python handler is reset on exec, an ignored one is not).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        run.proc = subprocess.Popen(
            [sys.executable, "-m", "contact_viewer.cli", *run.args],
            stdin=subprocess.PIPE if run.stdin is None else run.stdin,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
            env={**run.env, TAG: run.tag, "PYTHONUNBUFFERED": "1"}, cwd=run.cwd)
    finally:
        signal.signal(signal.SIGINT, previous)
    threading.Thread(target=_pump, args=(run,), daemon=True).start()


def _first(lines: Sequence[str], pattern: str | None) -> int | None:
    if pattern is None:
        return None
    return next((i for i, line in enumerate(lines) if re.search(pattern, line)), None)


def stop_runs(runs: Sequence[Run], start_timeout_s: float = 120.0) -> list[Stopped]:
    """Start every run, signal each at its point, and wait (see the module)."""
    for run in runs:
        _start(run)
    reached: dict[int, float] = {}
    sent: dict[int, float] = {}
    ended: dict[int, float] = {}
    hung: set[int] = set()
    missed: dict[int, str] = {}
    before: dict[int, list[str]] = {}
    deadline = time.monotonic() + start_timeout_s
    try:
        while len(ended) + len(missed) < len(runs):
            now = time.monotonic()
            for i, run in enumerate(runs):
                if i in ended or i in missed:
                    continue
                assert run.proc is not None
                open_ = _drain(run)
                if i not in sent:
                    at = _first(run.lines, run.point.after) if run.point.after is not None \
                        else (len(run.lines) - 1 if _has_child(run.proc.pid) else None)
                    if at is not None and i not in reached:
                        reached[i] = now
                        too_late = _first(run.lines[:at + 1], run.point.not_yet)
                        if too_late is not None:
                            missed[i] = f"{run.lines[too_late]!r} came before the point"
                            continue
                    if i in reached and now >= reached[i] + run.point.delay_s:
                        late = _first(run.lines, run.point.not_yet)
                        if late is not None:
                            missed[i] = (f"{run.lines[late]!r} came within "
                                         f"{run.point.delay_s} s of the point")
                            continue
                        before[i] = list(run.lines)
                        run.proc.send_signal(run.sig)
                        sent[i] = time.monotonic()
                    elif not open_ or run.proc.poll() is not None:
                        missed[i] = f"it exited ({run.proc.poll()}) before the point"
                    elif now > deadline:
                        missed[i] = f"no point in {start_timeout_s} s"
                    continue
                if run.proc.poll() is not None and not _tagged(run.tag):
                    ended[i] = time.monotonic()
                elif now > sent[i] + STOP_WITHIN_S:
                    ended[i] = now
                    hung.add(i)
            time.sleep(0.02)
        results = []
        for i, run in enumerate(runs):
            assert run.proc is not None
            survivors = [f"{p.pid} {p.name()}" for p in _tagged(run.tag)
                         if p.is_running()] if i in sent else []
            code = run.proc.poll() if i in sent and i not in hung else None
            results.append(Stopped(
                sig=run.sig if i in sent else None, code=code,
                seconds=ended.get(i, 0.0) - sent.get(i, 0.0), before=before.get(i, []),
                lines=run.lines, survivors=survivors, why=missed.get(i, "")))
        return results
    finally:
        for run in runs:
            for p in _tagged(run.tag):
                with contextlib.suppress(psutil.Error):
                    p.kill()
            if run.proc is not None:
                with contextlib.suppress(OSError):
                    run.proc.kill()
                run.proc.wait()
                time.sleep(0.1)
                _drain(run)

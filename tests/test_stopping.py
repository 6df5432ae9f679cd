"""SIGTERM and Ctrl-C stop every long-running command within 5 s, in any phase, with the
label files loadable (``contact_viewer.stopping``).

The mechanism first, in small child processes: the stop is not an ``Exception``, so ``except
Exception`` lets it through; code that swallows it anyway, or a main thread stuck where no
Python handler runs, is ended by the watchdog with the signal's status; a second signal
ends it at once; a deferred step finishes first; an ignored SIGINT stays ignored.

Then the commands. Each test runs the command three times side by side, as a user would start it, and signals
each run at one point of its start-up: right after its URL is printed, while the bag is read
and logged (a 60 s bag: seconds of logging, the signal sent a fraction of a second after the
URL, and the run fails if "ready" came first), and once it is ready (``tune`` then polls the
viewer's cursor on a terminal; ``view --serve`` serves). The three runs alternate SIGTERM and
SIGINT. A run fails if the command or any process it started (the viewer, its server, pool
workers) is alive 5 s after the signal (``stop_signals.STOP_WITHIN_S``).
"""

from __future__ import annotations

import contextlib
import os
import pty
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from child_env import headless_env
from stop_signals import Point, Run, Stopped, stop_runs
from viewer_harness import free_port, vulkan_missing

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.labels.store import load_labels
from contact_viewer.session.edit_lock import EditLock
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

_MISSING = vulkan_missing()
needs_viewer = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}")

#: The signals of the three runs at each point: both signals at every point.
SIGNALS = {"url": (signal.SIGTERM, signal.SIGINT, signal.SIGTERM),
           "logging": (signal.SIGINT, signal.SIGTERM, signal.SIGINT),
           "ready": (signal.SIGTERM, signal.SIGINT, signal.SIGTERM)}
#: Seconds after the URL at which the three runs of the logging point are signalled.
LOGGING_DELAYS_S = (0.1, 0.3, 0.5)


def _child(body: str, *, ignore_sigint: bool = False) -> subprocess.Popen[str]:
    """A Python process running ``body`` inside ``stopping.handling()`` (``body`` prints
    "ready" where a signal may come). A stop that reaches the end of the block prints
    ``stopped REASON STATUS``."""
    code = textwrap.dedent("""
        import signal, sys, time
        from contact_viewer import stopping
        with stopping.handling():
            try:
        {body}
            except KeyboardInterrupt:
                print("stopped", stopping.reason(), stopping.exit_status(), flush=True)
                sys.exit(stopping.exit_status())
        """).format(body=textwrap.indent(textwrap.dedent(body), " " * 8))
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN if ignore_sigint
                             else signal.default_int_handler)
    try:
        # Not in the checkout: ``python -c`` would import the package from there.
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, cwd=tempfile.gettempdir())
    finally:
        signal.signal(signal.SIGINT, previous)
    assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
    return proc


def _ended(proc: subprocess.Popen[str], within_s: float) -> tuple[int, str, str, float]:
    started = time.monotonic()
    out, err = proc.communicate(timeout=within_s)
    return proc.returncode, out, err, time.monotonic() - started


@pytest.mark.parametrize(("sig", "status", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                    (signal.SIGTERM, 143, "terminated")])
def test_a_signal_that_reaches_another_thread_still_stops_the_main_one(
        sig: int, status: int, word: str) -> None:
    """The kernel may deliver a signal sent to the process to any thread: the main thread,
    asleep in a system call, is woken to stop (not ended by the watchdog)."""
    proc = _child(f"""
        import threading

        def elsewhere():
            time.sleep(0.3)  # the main thread asleep by then
            signal.pthread_kill(threading.get_ident(), {int(sig)})
            time.sleep(60)

        threading.Thread(target=elsewhere, daemon=True).start()
        print("ready", flush=True)
        time.sleep(3600)
        """)
    code, out, err, seconds = _ended(proc, 10)
    assert (code, out, err) == (status, f"stopped {word} {status}\n", "")
    assert seconds < 2.0


def test_except_exception_does_not_swallow_the_stop() -> None:
    """As Rerun's logging calls and the cursor poll catch errors."""
    proc = _child("""
        while True:
            try:
                print("ready", flush=True)
                time.sleep(10)
            except Exception:
                print("swallowed", flush=True)
        """)
    proc.send_signal(signal.SIGTERM)
    code, out, err, _ = _ended(proc, 5)
    assert (code, out, err) == (143, "stopped terminated 143\n", "")


@pytest.mark.parametrize("body", [
    # code that swallows even the stop
    """
    while True:
        try:
            print("ready", flush=True)
            time.sleep(10)
        except BaseException:
            pass
    """,
    # a main thread where no Python handler runs (as inside a native call that does not
    # come back, which no signal wakes): the signal reaches another thread only
    """
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT,
                                              stopping.WAKE_SIGNAL})
    print("ready", flush=True)
    time.sleep(30)
    """])
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_the_watchdog_ends_what_does_not_stop(body: str, sig: int, status: int) -> None:
    from contact_viewer import stopping  # here: the command tests below run without it too

    proc = _child(body)
    time.sleep(0.3)  # in the sleep: past the bytecode where the main thread would see it
    proc.send_signal(sig)
    code, out, err, seconds = _ended(proc, 10)
    assert code == status and "stopped" not in out, err
    assert f"still running {stopping.GRACE_S:g} s after {signal.Signals(sig).name}" in err
    assert stopping.GRACE_S - 0.5 < seconds < stopping.GRACE_S + 1.5


def test_a_second_signal_ends_it_at_once() -> None:
    proc = _child("""
        while True:
            try:
                print("ready", flush=True)
                time.sleep(10)
            except BaseException:
                pass
        """)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    code, out, err, seconds = _ended(proc, 5)
    assert code == 130 and "stopped" not in out and "another SIGINT after SIGINT" in err
    assert seconds < 1.0


def test_a_deferred_step_finishes_before_the_stop() -> None:
    """As starting a viewer process and taking note of it."""
    proc = _child("""
        with stopping.deferred():
            print("ready", flush=True)
            time.sleep(1.0)
            print("step done", flush=True)
        print("after the step", flush=True)
        """)
    proc.send_signal(signal.SIGTERM)
    code, out, err, _ = _ended(proc, 5)
    assert (code, out, err) == (143, "step done\nstopped terminated 143\n", "")


def test_an_ignored_sigint_stays_ignored() -> None:
    """``nohup`` and background jobs start commands with SIGINT ignored."""
    proc = _child("print('ready', flush=True)\ntime.sleep(30)", ignore_sigint=True)
    proc.send_signal(signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    code, out, _, _ = _ended(proc, 5)
    assert (code, out) == (143, "stopped terminated 143\n")


def test_handling_gives_back_the_handlers_it_replaced() -> None:
    from contact_viewer import stopping

    before = {s: signal.getsignal(s) for s in stopping.STOP_SIGNALS}
    with stopping.handling():
        assert all(signal.getsignal(s) is not before[s] for s in before)
    assert {s: signal.getsignal(s) for s in stopping.STOP_SIGNALS} == before
    assert signal.set_wakeup_fd(-1) == -1  # none left set
    assert stopping.received() is None and stopping.exit_status() == 130


@pytest.fixture(scope="module")
def long_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """60 s of 44.1 kHz audio and 30 fps JPEG frames: seconds of reading and logging."""
    folder = tmp_path_factory.mktemp("stop_long")
    return write_bag(folder / "long_leaf1.bag", BagSpec(
        duration_s=60.0, sample_rate=44100, image_encoding="jpeg", width=160, height=120,
        fps=30.0, contacts=((3.0, 5.5), (9.0, 11.5), (30.0, 33.0))))


def _bag_for(point: str, ros1_bag: BagTruth, long_bag: BagTruth) -> BagTruth:
    return long_bag if point == "logging" else ros1_bag


def _point(point: str, url: str, ready: str, i: int) -> Point:
    if point == "url":
        return Point(url)
    if point == "logging":
        return Point(url, LOGGING_DELAYS_S[i], not_yet=ready)
    return Point(ready)


def _check_labels(bag: BagTruth, labels: Path, *, written: bool) -> None:
    """The label file, where there is one, loads; its lock is free."""
    path = labels / f"{bag.path.stem}.contact.json"
    if written or path.exists():
        assert load_labels(path, expected_fingerprint=fingerprint(bag.path).to_dict())
    lock = EditLock(path)
    assert lock.acquire() is None, "the edit lock is still held"
    lock.release()


def _check(results: list[Stopped], expected: int | None = None) -> None:
    problems = []
    for r in results:
        if r.sig is not None:  # shown with -s: how far from the limit each stop was
            print(f"{signal.Signals(r.sig).name}: exit {r.code} in {r.seconds:.2f} s")
        try:
            r.check(expected)
        except AssertionError as err:
            problems.append(str(err))
    assert not problems, "\n\n".join(problems)


@pytest.mark.parametrize("point", ["url", "logging", "ready"])
def test_annotate_stops(point: str, ros1_bag: BagTruth, long_bag: BagTruth,
                        tmp_path: Path) -> None:
    bag = _bag_for(point, ros1_bag, long_bag)
    runs = [Run(["annotate", "--no-browser", str(bag.path), "--labels-dir",
                 str(tmp_path / f"labels{i}")], sig,
                _point(point, r"open http://127\.0\.0\.1", r"^ready: labels in", i),
                headless_env(tmp_path / f"xdg{i}"), tmp_path)
            for i, sig in enumerate(SIGNALS[point])]
    results = stop_runs(runs)
    _check(results)
    for i, r in enumerate(results):
        _check_labels(bag, tmp_path / f"labels{i}", written=point == "ready")
        if point == "ready":
            assert any(line.endswith(f"labels saved in {tmp_path / f'labels{i}'}"
                                     f"/{bag.path.stem}.contact.json") for line in r.lines), r.lines


@contextlib.contextmanager
def _terminals(n: int) -> Iterator[list[int]]:
    """``n`` pseudo-terminals (their slave ends): tune reads single keys and polls the
    viewer's cursor for its status line."""
    pairs = [pty.openpty() for _ in range(n)]
    try:
        yield [slave for _, slave in pairs]
    finally:
        for master, slave in pairs:
            os.close(master)
            os.close(slave)


@needs_viewer
@pytest.mark.parametrize("point", ["url", "logging", "ready"])
def test_tune_stops(point: str, ros1_bag: BagTruth, long_bag: BagTruth, tmp_path: Path) -> None:
    """With its headless viewer; once ready, on a terminal (keys, the cursor polled)."""
    bag = _bag_for(point, ros1_bag, long_bag)
    with _terminals(3) as ttys:
        runs = [Run(["tune", str(bag.path), "--headless", "--labels-dir",
                     str(tmp_path / f"labels{i}")], sig,
                    _point(point, r"viewer at rerun\+http://", r"^ready:", i),
                    headless_env(tmp_path / f"xdg{i}"), tmp_path, stdin=ttys[i])
                for i, sig in enumerate(SIGNALS[point])]
        results = stop_runs(runs)
    _check(results)
    for i in range(3):
        _check_labels(bag, tmp_path / f"labels{i}", written=point == "ready")


@pytest.mark.parametrize("point", ["url", "logging", "ready"])
def test_view_serve_stops(point: str, ros1_bag: BagTruth, tmp_path: Path) -> None:
    """``view --serve`` of three bags: its server up (before the first bag is logged), the
    second bag being logged (after the first one's line), and serving (exit 0 there: Ctrl-C
    is how serving ends)."""
    folder = tmp_path / "bags"
    folder.mkdir()
    for k in range(3):
        os.link(ros1_bag.path, folder / f"copy{k}_{ros1_bag.path.name}")
    points = {"url": Point(None), "logging": Point(r"copy0_.*: 15\.0 s, ",
                                                             not_yet="serving"),
              "ready": Point(r"^press Ctrl-C to stop serving")}
    runs = []
    for i, sig in enumerate(SIGNALS[point]):
        grpc, web = free_port(), free_port()
        runs.append(Run(["view", str(folder), "--serve", "--port", str(grpc), "--web-port",
                         str(web)], sig, points[point], headless_env(tmp_path / f"xdg{i}"),
                        tmp_path))
    _check(stop_runs(runs), 0 if point == "ready" else None)


@pytest.mark.parametrize("point", ["first", "pool", "later"])
def test_segment_stops(point: str, ros1_bag: BagTruth, tmp_path: Path) -> None:
    """``segment`` of a folder of bags, in this process (``first``) or 2 worker processes;
    the label files written are whole, some bags were not done."""
    folder = tmp_path / "bags"
    folder.mkdir()
    n_bags = 40
    for k in range(n_bags):
        os.link(ros1_bag.path, folder / f"copy{k:03d}_{ros1_bag.path.name}")
    workers = "1" if point == "first" else "2"
    at = Point(r"segment \[4/", 0.3) if point == "later" else Point(r"segment \[1/")
    runs = [Run(["segment", str(folder), "--workers", workers, "--labels-dir",
                 str(tmp_path / f"labels{i}")], sig, at, headless_env(tmp_path / f"xdg{i}"),
                tmp_path)
            for i, sig in enumerate(SIGNALS["url" if point != "pool" else "logging"])]
    _check(stop_runs(runs))
    for i in range(3):
        written = list((tmp_path / f"labels{i}").glob("*.contact.json"))
        assert 1 <= len(written) < n_bags
        for path in written:
            assert load_labels(path, expected_fingerprint=fingerprint(ros1_bag.path).to_dict())

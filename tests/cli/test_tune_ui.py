"""``cli.tune_ui``: what the terminal binds is the key table the annotate page is served
(``session.tune_input``), each key typed into a real pseudo-terminal and read by the key loop
itself (``run_keys``), on a real tune session of a bag (its recording goes nowhere)."""

from __future__ import annotations

import io
import os
import pty
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import rerun as rr

from blueprints import paths
from contact_viewer.cli.tune_commands import Outcome, TuneCommands
from contact_viewer.cli.tune_ui import KEY_HELP, run_keys, run_lines
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.tune_input import NUDGE_KEYS, TERMINAL_KEYS, TUNE_KEYS
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag
from contact_viewer.viewer.tune import LiveTune, open_live_tune


class Recorded(TuneCommands):
    """The session's commands, each line run also kept, in order."""

    def __init__(self, live: LiveTune) -> None:
        super().__init__(live)
        self.lines: list[str] = []

    def execute(self, line: str) -> Outcome:
        self.lines.append(line)
        return super().execute(line)


class Screen(io.StringIO):
    """The terminal's output, readable while the key loop writes it."""

    def __init__(self) -> None:
        super().__init__()
        self.lock = threading.Lock()

    def write(self, text: str) -> int:
        with self.lock:
            return super().write(text)

    def text(self) -> str:
        with self.lock:
            return self.getvalue()


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("tune_keys") / "synthetic_leaf1.bag",
                     BagSpec(duration_s=8.0, contacts=((2.0, 4.0),), width=64, height=48,
                             fps=5.0))


@pytest.fixture
def commands(bag: BagTruth, tmp_path: Path) -> Iterator[Recorded]:
    rec = rr.RecordingStream(paths.APP_ID, recording_id="tune-keys-test")
    rec.set_sinks()  # nothing shows it (as tune without a viewer)
    live = open_live_tune(bag.path, rec, settings=SessionSettings(labels_dir=tmp_path),
                          user="ana")
    try:
        yield Recorded(live)
    finally:
        rec.disconnect()


def _until(predicate: Callable[[], bool], what: str, screen: Screen) -> None:
    deadline = time.monotonic() + 20.0
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}; the terminal shows:\n{screen.text()}")
        time.sleep(0.01)


def _longer_than(lines: list[str], n: int) -> Callable[[], bool]:
    return lambda: len(lines) > n


def test_the_terminal_binds_the_shared_table(commands: Recorded) -> None:
    master, slave = pty.openpty()
    screen = Screen()
    stdin = os.fdopen(slave, "r", closefd=False)
    done: list[int] = []
    loop = threading.Thread(target=lambda: done.append(run_keys(commands, stdin, screen)),
                            daemon=True)
    loop.start()
    bound: dict[str, str] = {}
    nudged: dict[str, float] = {}
    try:
        # (typed once the loop shows its status: the terminal is in single keys by then)
        _until(lambda: "alpha=" in screen.text(), "the status line", screen)
        # Typed as the terminal sends them (ctrl+r is its control character), each after an
        # unbound key (which runs nothing); the nudges forward first (the cursor stays inside
        # the bag), q last.
        keys = [k for k in {**TUNE_KEYS, **TERMINAL_KEYS} if k != "q"]
        nudges = sorted(NUDGE_KEYS, key=lambda k: -NUDGE_KEYS[k])
        for key in [*keys, *nudges, "q"]:
            os.write(master, b"z")
            n = len(commands.lines)
            before_s = commands.cursor_s()
            typed = b"\x12" if key == "ctrl+r" else key.encode()
            os.write(master, typed)
            if TUNE_KEYS.get(key) == "relabel":  # the terminal asks for the class
                _until(lambda: screen.text().endswith("relabel the interval at the cursor as: "),
                       "the relabel prompt", screen)
                time.sleep(0.2)
                os.write(master, b"twig\n")
            _until(_longer_than(commands.lines, n), f"the command of {key!r}", screen)
            assert len(commands.lines) == n + 1, commands.lines[n:]
            line = commands.lines[-1]
            if key in NUDGE_KEYS:
                assert line.startswith("goto "), (key, line)
                nudged[key] = round(float(line.split()[1]) - before_s, 3)
            else:
                bound[key] = line
        loop.join(timeout=20)
        assert done == [0]
    finally:
        os.close(master)
        os.close(slave)
    expected = {**TUNE_KEYS, **TERMINAL_KEYS}
    expected["r"] = "relabel twig"
    assert bound == expected
    assert nudged == NUDGE_KEYS
    assert "quit" in commands.lines and commands.lines[-1] == "quit"


def test_lines_refuse_what_is_no_number(commands: Recorded) -> None:
    """Lines mode: a word that is no finite number is refused with its message
    (``session.tune_input.finite_number``), and nothing changes."""
    before = commands.session.params
    out = io.StringIO()
    script = "set alpha_offset abc\ngoto inf\nset beta_factor nan\nset alpha_offset 0.2\n"
    assert run_lines(commands, io.StringIO(script), out) == 0
    lines = out.getvalue().splitlines()
    assert lines[:6] == ["> set alpha_offset abc", "error: 'abc' is not a number",
                         "> goto inf", "error: 'inf' must be a finite number",
                         "> set beta_factor nan", "error: 'nan' must be a finite number"]
    assert lines[6] == "> set alpha_offset 0.2" and lines[7].startswith("alpha_offset")
    assert commands.session.params == before.replace(alpha_offset=0.2)


def test_the_key_help_names_every_key_the_terminal_binds() -> None:
    """The one-line help the terminal shows lists each bound key (``ctrl+r`` as ``^R``)."""
    shown = set(KEY_HELP.replace("/", " ").split())
    bound = [*TUNE_KEYS, *NUDGE_KEYS, *TERMINAL_KEYS, ":"]
    missing = [key for key in bound if key.replace("ctrl+r", "^R") not in shown]
    assert not missing, f"keys bound but not in KEY_HELP: {missing}"

"""Terminal front end of ``contact-viewer tune``.

Two modes, picked by what stdin is:

* **Lines** (stdin is a pipe or file, e.g. a script or a test): one command a line (see
  ``contact_viewer.cli.tune_commands.HELP``); each is echoed as ``> command`` followed by its
  message (``error: ...`` when refused). Ends at ``quit`` or at the end of the input.
* **Keys** (stdin is a terminal): single-key shortcuts (the table the annotate page binds
  too, ``session.tune_input``; :func:`bound_command`), ``:`` for a command line, ``r`` to
  relabel (asks for the class), and a status line (parameters, time cursor,
  interval under it, last message) that follows the viewer's cursor as it moves.

Ctrl-C and SIGTERM end the session cleanly; every change was saved when it was made, and
saves are atomic, so nothing saved before is lost.
"""

from __future__ import annotations

import os
import select
import shutil
import sys
from typing import IO, Any

from contact_viewer import stopping
from contact_viewer.cli.tune_commands import Outcome, TuneCommands
from contact_viewer.session.tune_input import NUDGE_KEYS, TERMINAL_KEYS, TUNE_KEYS


def bound_command(key: str) -> str | None:
    """The command the terminal binds to ``key`` (one character as read, a control key as
    its control character), from the table both front ends share
    (``session.tune_input.TUNE_KEYS``) or the terminal's own (``TERMINAL_KEYS``); None for
    a key bound to no command (the cursor nudges, ``:`` and the unbound)."""
    name = f"ctrl+{chr(ord(key) + 96)}" if len(key) == 1 and 0 < ord(key) < 27 else key
    return TUNE_KEYS.get(name) or TERMINAL_KEYS.get(name)


KEY_HELP = ("keys: a/A alpha -/+  b/B beta  d/D delta_min  g/G gamma  w/W smoothing | "
            "s split  x delete  m merge  [ start  ] end  r relabel  f flip | u undo  U/^R redo  "
            "S save | , . cursor -/+0.1 s  < > -/+1 s | : command  i intervals  ?/h help  q quit")

#: Seconds between status refreshes while no key is pressed (follows the viewer's cursor).
REFRESH_S = 0.25


def format_outcome(line: str, outcome: Outcome) -> str:
    """The echo of one command and its message, as lines mode prints it."""
    text = f"> {line}"
    if outcome.message:
        prefix = "" if outcome.ok else "error: "
        text += "\n" + prefix + outcome.message
    return text


def run_lines(commands: TuneCommands, stdin: IO[str], stdout: IO[str]) -> int:
    """Read commands line by line until ``quit`` or the end of ``stdin``; return 0."""
    for raw in iter(stdin.readline, ""):
        line = raw.strip()
        if not line:
            continue
        outcome = commands.execute(line)
        print(format_outcome(line, outcome), file=stdout, flush=True)
        if outcome.quit:
            break
    return 0


class _Terminal:
    """Cbreak mode on a TTY with a status line at the bottom."""

    def __init__(self, fd: int, out: IO[str]) -> None:
        import termios

        self.fd = fd
        self.out = out
        self._saved: Any = termios.tcgetattr(fd)
        self.status = ""

    def cbreak(self) -> None:
        import tty

        tty.setcbreak(self.fd)

    def restore(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def show_status(self, text: str) -> None:
        width = shutil.get_terminal_size((120, 24)).columns
        self.status = text
        self.out.write("\r\x1b[K" + text[: max(10, width - 1)])
        self.out.flush()

    def message(self, text: str) -> None:
        self.out.write("\r\x1b[K" + text.replace("\n", "\r\n\x1b[K") + "\r\n")
        self.show_status(self.status)

    def prompt(self, question: str) -> str | None:
        """Ask for a line in cooked mode; None on ctrl-d."""
        self.out.write("\r\x1b[K" + question)
        self.out.flush()
        self.restore()
        try:
            chunks: list[bytes] = []
            while True:
                b = os.read(self.fd, 1)
                if not b:
                    return None
                if b == b"\n":
                    return b"".join(chunks).decode("utf-8", "replace").strip()
                chunks.append(b)
        finally:
            self.cbreak()

    def key(self, timeout_s: float) -> str | None:
        """One key, or None after ``timeout_s`` seconds."""
        ready, _, _ = select.select([self.fd], [], [], timeout_s)
        if not ready:
            return None
        data = os.read(self.fd, 1)
        if data == b"\x1b":  # swallow the rest of an escape sequence (arrow keys)
            while select.select([self.fd], [], [], 0.01)[0]:
                os.read(self.fd, 1)
            return None
        return data.decode("utf-8", "replace") if data else "q"


def run_keys(commands: TuneCommands, stdin: IO[str], stdout: IO[str], ready: str = "") -> int:
    """The single-key terminal UI; returns 0 after ``q``."""
    term = _Terminal(stdin.fileno(), stdout)
    last = "ready"
    term.cbreak()
    if ready:
        print(ready, file=stdout, flush=True)
    try:
        term.message(KEY_HELP)
        term.show_status(f"{commands.status_line()} | {last}")
        while True:
            key = term.key(REFRESH_S)
            if key is None:
                status = f"{commands.status_line()} | {last}"
                if status != term.status:
                    term.show_status(status)
                continue
            command = bound_command(key)
            if key in NUDGE_KEYS:
                t = min(max(commands.cursor_s() + NUDGE_KEYS[key], 0.0), commands.duration_s)
                command = f"goto {t:.3f}"
            elif command == "relabel":  # the class is asked for
                label = term.prompt("relabel the interval at the cursor as: ")
                command = f"relabel {label}" if label else None
            elif key == ":":
                command = term.prompt(": ")
            if not command:
                continue
            outcome = commands.execute(command)
            if outcome.message and (not outcome.ok or "\n" in outcome.message
                                    or command in ("help", "intervals")):
                term.message(("error: " if not outcome.ok else "") + outcome.message)
            last = outcome.message.splitlines()[0] if outcome.message else command
            if not outcome.ok:
                last = "error: " + last
            term.show_status(f"{commands.status_line()} | {last}")
            if outcome.quit:
                term.message(outcome.message)
                return 0
    finally:
        term.restore()
        stdout.write("\n")
        stdout.flush()


def run_ui(commands: TuneCommands, stdin: IO[str] | None = None,
           stdout: IO[str] | None = None, ready: str = "") -> int:
    """Drive ``commands`` from ``stdin``: keys on a terminal, lines otherwise.

    ``ready`` is printed once input is accepted: on a terminal only after it is switched
    to single keys, so a key pressed on seeing it is not held in the line buffer.

    Returns the exit status: 0 after ``quit`` or the end of the input, 130 after Ctrl-C,
    143 after SIGTERM (the label file holds every change made before either).
    """
    stdin = stdin if stdin is not None else sys.stdin
    stdout = stdout if stdout is not None else sys.stdout
    try:
        if stdin.isatty():
            return run_keys(commands, stdin, stdout, ready)
        if ready:
            print(ready, file=stdout, flush=True)
        return run_lines(commands, stdin, stdout)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (contact_viewer.stopping)
        print(f"{stopping.reason()}; labels saved in {commands.label_path}", file=stdout,
              flush=True)
        return stopping.exit_status()

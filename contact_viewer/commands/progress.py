"""How a command reports while it works: one reporter for every command.

Commands print nothing themselves; they tell a :class:`Progress` what happens. ``Progress()``
shows nothing and only keeps the warnings and errors (:attr:`Progress.messages`), for scripts
and notebooks that read what the command returns; the command line passes
``Progress.console(...)``:

- a bar, redrawn on stderr, when stderr is a terminal and there is more than one bag;
- without a terminal and with ``lines=True``, one plain line per finished bag on stderr
  (``segment [2/5] a.bag: new``);
- notes (a line per bag, the tables) on stdout, without breaking the bar;
- warnings and errors on stderr (``contact-viewer: warning: ...``), an error with its
  traceback when ``debug``;
- within one bag, the windows its encoders have done (:meth:`Progress.windows`, a batch at
  a time): on the bar's line on a terminal, else a plain line on stderr
  (``embedding a.bag: windows 8/36``) for a bag's first batch, then at most every
  :attr:`Progress.window_line_s` seconds, and its last.
"""

from __future__ import annotations

import shutil
import sys
import time
import traceback
from pathlib import Path
from typing import IO

from contact_viewer.commands.failure import Failure
from contact_viewer.errors import ContactViewerError

#: The name in front of warnings and errors.
PROG = "contact-viewer"


class Progress:
    """Progress over a command's bags, and the lines it reports on the way.

    Args:
        stream: where the bar, warnings and errors go (None: nowhere).
        notes: where notes go (None: nowhere).
        lines: off a terminal, one plain line per finished bag on ``stream``.
        debug: print the traceback of the exception being handled with an error.
        warnings: print warnings (False: only keep them in :attr:`messages`).
    """

    def __init__(self, *, stream: IO[str] | None = None, notes: IO[str] | None = None,
                 lines: bool = False, debug: bool = False, warnings: bool = True) -> None:
        self.stream = stream
        self.notes = notes
        self.lines = lines
        self.debug = debug
        self.warnings = warnings
        #: Every warning and error reported, as printed (without the program name).
        self.messages: list[str] = []
        self.total = 0
        self.done = 0
        self.verb = ""
        self._current = ""
        self._drawn = False
        self._detail = ""
        self._window_at = 0.0

    #: Off a terminal, seconds between two window lines of one bag (first and last always).
    window_line_s = 10.0
    #: On a terminal, seconds between two redraws of the window count.
    window_draw_s = 0.25

    @classmethod
    def console(cls, *, lines: bool = False, debug: bool = False, warnings: bool = True
                ) -> Progress:
        """The command line's reporter: bar and messages on stderr, notes on stdout."""
        return cls(stream=sys.stderr, notes=sys.stdout, lines=lines, debug=debug,
                   warnings=warnings)

    @property
    def tty(self) -> bool:
        """Whether a bar is drawn (a terminal, and more than one bag)."""
        return self.stream is not None and self.total > 1 and self.stream.isatty()

    def begin(self, total: int, verb: str) -> None:
        """Start counting ``total`` bags; ``verb`` names the work (``evaluating``)."""
        self.total, self.verb, self.done, self._current = total, verb, 0, ""

    def start(self, name: str) -> None:
        """Work on ``name`` begins (shown on the bar)."""
        self._current, self._detail = name, ""
        self._draw()

    def windows(self, done: int, total: int, name: str | None = None) -> None:
        """Within one bag (``name``, default the one :meth:`start` named): the encoders have
        done ``done`` of its ``total`` windows. Throttled (see the module docstring)."""
        if self.stream is None:
            return
        if name is not None:
            self._current = Path(name).name
        now = time.monotonic()
        first, last = done <= 0 or self._detail == "", done >= total
        if self.stream.isatty():
            self._detail = f"windows {done}/{total}"
            if first or last or now - self._window_at >= self.window_draw_s:
                self._window_at = now
                self._draw(force=True)
        else:
            due = now - self._window_at >= self.window_line_s
            self._detail = "" if last else f"windows {done}/{total}"
            if first or last or due:
                self._window_at = now
                print(f"embedding {self._current}: windows {done}/{total}", file=self.stream,
                      flush=True)
        if last:
            self._detail = ""

    def advance(self, name: str | None = None, status: str | None = None) -> None:
        """One more bag is done (``name``, with its ``status`` on a plain line)."""
        self.done += 1
        self._detail = ""
        if name is not None:
            self._current = Path(name).name
        if self.tty:
            self._draw()
        elif self.lines and self.stream is not None and self.total > 1:
            print(f"{self.verb} [{self.done}/{self.total}] {name or self._current}"
                  + (f": {status}" if status else ""), file=self.stream, flush=True)

    def note(self, line: str) -> None:
        """A line for the reader (a bag's summary, a table), on ``notes``."""
        self._write(self.notes, line)

    def warn(self, message: str) -> None:
        """A warning: ``contact-viewer: warning: MESSAGE`` on ``stream``."""
        self.messages.append(f"warning: {message}")
        if self.warnings:
            self._write(self.stream, f"{PROG}: warning: {message}")

    def error(self, message: str, *, details: str | None = None) -> None:
        """An error: ``contact-viewer: error: MESSAGE`` on ``stream``; with ``debug`` the
        traceback being handled (or ``details``, a worker's traceback) first."""
        self.messages.append(f"error: {message}")
        if self.debug and self.stream is not None:
            self.clear()
            if details:
                print(details.rstrip(), file=self.stream)
            elif sys.exc_info()[0] is not None:
                traceback.print_exc(file=self.stream)
        self._write(self.stream, f"{PROG}: error: {message}")

    def fail(self, path: Path, err: ContactViewerError) -> Failure:
        """Report that ``path`` failed with ``err`` (call it in the ``except``), count it as
        done, and return the :class:`Failure`."""
        failure = Failure.of(path, err)
        self.error(failure.message)
        self.advance(str(path), "error")
        return failure

    def clear(self) -> None:
        """Remove the bar (before something else is printed)."""
        if self._drawn and self.stream is not None:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False

    def close(self) -> None:
        """The work is over: remove the bar."""
        self.clear()

    def _write(self, stream: IO[str] | None, line: str) -> None:
        if stream is None:
            return
        self.clear()
        print(line, file=stream, flush=True)
        self._draw()

    def _draw(self, *, force: bool = False) -> None:
        """Redraw the bar (``force``: also for a single bag, as long as it is a terminal)."""
        if self.stream is None or not (self.tty or ((force or self._detail)
                                       and self.stream.isatty())):
            return
        width = shutil.get_terminal_size((80, 24)).columns
        bar = 30
        filled = bar * self.done // max(self.total, 1)
        text = (f"{self.verb} [{'#' * filled}{'.' * (bar - filled)}] {self.done}/{self.total} "
                f"{self._current}" + (f" {self._detail}" if self._detail else ""))
        self.stream.write("\r\x1b[K" + text[: max(10, width - 1)])
        self.stream.flush()
        self._drawn = True

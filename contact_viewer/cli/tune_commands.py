"""The commands of ``contact-viewer tune``: one line in, one :class:`Outcome` out.

:class:`TuneCommands` parses a command line (see :data:`HELP`), takes the time of an edit
from the viewer's cursor (or the last ``goto``), runs it on the session model
(``session.tuning.TuningSession``, which shows the change in the viewer and saves it) and
words the result. ``cli.tune_ui`` feeds it lines or keys from the terminal.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from contact_viewer.errors import ContactViewerError, ParameterError
from contact_viewer.session.tune_input import finite_number
from contact_viewer.session.tuning import EDITS, TuneChange, TuningSession
from contact_viewer.viewer.tune import LiveTune

HELP = """commands (times in seconds from the bag's start, the viewer's time timeline):
  set PARAM VALUE     set a parameter (alpha_offset, beta_factor, delta_min_s, gamma_squeeze_s,
                      smoothing_s, min_contrast, noise_k, noise_percentile, signal_percentile;
                      short names alpha, beta, delta_min, gamma, smoothing work too)
  step PARAM +1|-1    change a parameter by one step (alpha 0.01, beta 0.05, delta_min 0.05 s,
                      gamma 0.05 s, smoothing 0.005 s, noise_k 0.5)
  preset NAME         load a parameter preset (paper, tree_classifier)
  goto T              move the time cursor to T seconds
  split | delete | merge | start | end | relabel LABEL | flip
                      edit the interval at the time cursor (merge: with the next one;
                      start/end: move its start/end to the cursor)
  undo | redo         undo or redo the last change (parameters or edits)
  intervals           list the intervals;  status: parameters and cursor;  params
  save                save the label file (every change is already saved at once)
  quit                leave (the label file is saved)"""


@dataclass(frozen=True)
class Outcome:
    """What one command did.

    Attributes:
        ok: False when the command was refused (the message says why); the session goes on.
        message: one or more lines for the user.
        changed: the label document changed (and was saved).
        quit: the user asked to leave.
        latency_ms: for parameter changes, milliseconds from the command to the new
            generation logged and flushed to the viewer (the save not included).
        save_ms: milliseconds the atomic save of the label file took, when it ran.
    """

    ok: bool
    message: str
    changed: bool = False
    quit: bool = False
    latency_ms: float | None = None
    save_ms: float | None = None


class TuneCommands:
    """Command lines for a :class:`~contact_viewer.viewer.tune.LiveTune`."""

    def __init__(self, live: LiveTune) -> None:
        self.live = live
        self._goto_s = live.open_s  # the cursor at open: the first camera frame

    @property
    def session(self) -> TuningSession:
        return self.live.session

    @property
    def label_path(self) -> Path:
        return self.live.session.label_path

    @property
    def duration_s(self) -> float:
        return self.live.session.duration_s

    def cursor_s(self) -> float:
        """The time cursor, seconds from the bag's start: the viewer's when it shows this
        recording, else the last ``goto`` (the first camera frame's time at the start)."""
        if self.live.cursor is not None:
            t = self.live.cursor.time_s()
            if t is not None:
                return t
        return self._goto_s

    def status_line(self, t_s: float | None = None) -> str:
        """One line: parameters, cursor, interval under it, counts."""
        session = self.session
        p = session.params
        t = self.cursor_s() if t_s is None else t_s
        seg = session.interval_at(t)
        here = (f"{seg.label} [{seg.start_s:.3f}, {seg.end_s:.3f}] s {seg.source}"
                if seg is not None else "no interval")
        segments = session.doc.segments
        n_contact = sum(s.contact for s in segments)
        return (f"alpha={p.alpha_offset:g} beta={p.beta_factor:g} delta_min={p.delta_min_s:g}s "
                f"gamma={p.gamma_squeeze_s:g}s smoothing={p.smoothing_s:g}s | t={t:.3f}s: "
                f"{here} | {len(segments)} intervals ({n_contact} contact)")

    def describe_intervals(self) -> str:
        """The intervals, one a line."""
        segments = self.session.doc.segments
        if not segments:
            return "no intervals"
        return "\n".join(
            f"{i:3d}  [{s.start_s:8.3f}, {s.end_s:8.3f}] s  "
            f"{'contact' if s.contact else 'non-contact':11s}  {s.label:8s}  {s.source}"
            for i, s in enumerate(segments))

    def execute(self, line: str) -> Outcome:
        """Run one command line (see :data:`HELP`). User errors come back as ``ok=False``."""
        try:
            words = shlex.split(line, comments=True)
        except ValueError as err:
            return Outcome(False, f"cannot parse {line!r}: {err}")
        if not words:
            return Outcome(True, "")
        try:
            return self._dispatch(words[0].lower(), words[1:])
        except ContactViewerError as err:  # refused; or the label file could not be written
            return Outcome(False, _message(err))

    def set_params(self, changes: Mapping[str, float]) -> Outcome:
        """Set several parameters at once (one undoable change; the command line's)."""
        try:
            return self._params(self.session.set_params(changes))
        except ContactViewerError as err:
            return Outcome(False, _message(err))

    def close(self) -> None:
        self.live.close()

    # -- internals ------------------------------------------------------------------------

    def _dispatch(self, cmd: str, args: list[str]) -> Outcome:
        def want(n: int, usage: str) -> None:
            if len(args) != n:
                raise ParameterError(f"usage: {usage}")

        session = self.session
        if cmd in ("quit", "exit", "q"):
            return Outcome(True, f"labels saved in {session.label_path}", quit=True)
        if cmd in ("help", "?", "h"):
            return Outcome(True, HELP)
        if cmd == "set":
            want(2, "set PARAM VALUE")
            return self._params(session.set_param(args[0], finite_number(args[1])))
        if cmd == "step":
            want(2, "step PARAM +1|-1")
            return self._params(session.step_param(args[0], _direction(args[1])))
        if cmd == "preset":
            want(1, "preset NAME")
            return self._params(session.apply_preset(args[0]))
        if cmd == "goto":
            want(1, "goto T (seconds from the bag's start)")
            return self.goto(finite_number(args[0]))
        if cmd in EDITS:
            if cmd == "relabel":
                want(1, "relabel LABEL")
            else:
                want(0, cmd)
            return self._edit(cmd, args[0] if args else None)
        if cmd in ("undo", "redo"):
            want(0, cmd)
            change = session.undo() if cmd == "undo" else session.redo()
            return Outcome(True, f"{change.what}; {len(change.current.segments)} intervals",
                           changed=True, save_ms=change.save_ms)
        if cmd == "save":
            want(0, "save")
            ms = session.save()
            return Outcome(True, f"saved {session.label_path} ({ms:.1f} ms)", save_ms=ms)
        if cmd == "status":
            return Outcome(True, self.status_line())
        if cmd == "params":
            return Outcome(True, ", ".join(f"{k}={v:g}"
                                           for k, v in session.params.to_dict().items()))
        if cmd in ("intervals", "list", "ls"):
            return Outcome(True, self.describe_intervals())
        raise ParameterError(f"unknown command {cmd!r}; type help")

    def goto(self, t_s: float) -> Outcome:
        """Move the time cursor to ``t_s`` seconds from the bag's start."""
        duration = self.session.duration_s
        if not (math.isfinite(t_s) and 0.0 <= t_s <= duration):
            raise ParameterError(f"goto {t_s:g}: must be in [0, {duration:.3f}] seconds")
        self._goto_s = float(t_s)
        where = "no viewer"
        cursor = self.live.cursor
        if cursor is not None:
            where = "viewer" if cursor.seek(t_s) else (
                f"viewer did not follow: {cursor.last_error or 'timeout'}")
        return Outcome(True, f"cursor at {t_s:.3f} s ({where}); {self.status_line(t_s)}")

    def _params(self, change: TuneChange) -> Outcome:
        current = change.current
        n_contact = sum(s.contact for s in current.segments)
        warn = "".join(f"\n  note: {w}" for w in change.warnings)
        # ``what`` names the parameters and the thresholds, old -> new.
        return Outcome(True, f"{change.what}; {len(current.segments)} intervals ({n_contact} "
                             f"contact) [re-logged in {change.shown_ms:.1f} ms]{warn}",
                       changed=True, latency_ms=change.shown_ms, save_ms=change.save_ms)

    def _edit(self, name: str, label: str | None) -> Outcome:
        t = self.cursor_s()
        change = self.session.edit(name, t, label=label)
        seg = self.session.interval_at(t)
        now = (f"; at the cursor: {seg.label} [{seg.start_s:.3f}, {seg.end_s:.3f}] s"
               if seg is not None else "; no interval at the cursor")
        return Outcome(True, f"{change.what}; {len(change.previous.segments)} -> "
                             f"{len(change.current.segments)} intervals{now}",
                       changed=True, save_ms=change.save_ms)


def _message(err: ContactViewerError) -> str:
    """A refusal's message (a parameter names no file); other errors name theirs."""
    return err.message if isinstance(err, ParameterError) else str(err)


def _direction(text: str) -> int:
    aliases = {"+": 1, "-": -1, "up": 1, "down": -1}
    if text in aliases:
        return aliases[text]
    try:
        value = int(text)
    except ValueError as err:
        raise ParameterError(f"step takes +1 or -1 (or +N / -N), found {text!r}") from err
    if value == 0:
        raise ParameterError("step 0 changes nothing: use +1 or -1")
    return value

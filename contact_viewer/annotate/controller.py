"""The page's actions on the tune session, and the page's state as JSON.

:class:`AnnotatePage` is what the server serves: first ``loading`` (the bag is being read),
then ``ready`` (a ``viewer.tune.LiveTune``: the same ``session.tuning.TuningSession`` as
``contact-viewer tune``, its edits, history, label file and provenance) or ``failed`` (the
message shown on the page). One page edits at a time: the first page to ask is the editor,
the others are read-only until it has been silent for :data:`EDITOR_TIMEOUT_S` seconds (its
tab was closed); a process that could not take the label file's lock is read-only for all.

Times are seconds from the bag's first message; parameters are in their own units
(``segments.params.SegmentationParams``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from contact_viewer.annotate.strip import StripData, interval_json
from contact_viewer.errors import ContactViewerError, ParameterError
from contact_viewer.segments.classes import CLASS_COLORS, CLASSES
from contact_viewer.segments.params import PRESETS
from contact_viewer.session.tune_input import NUDGE_KEYS, TUNE_KEYS, finite_number
from contact_viewer.session.tuning import EDITS, STEPS, TuneChange, TuningSession

#: Seconds without a request from the editing page before another page may edit.
EDITOR_TIMEOUT_S = 10.0

#: The sliders' ranges, (low, high) in the parameter's unit (a value outside widens them).
RANGES: dict[str, tuple[float, float]] = {
    "alpha_offset": (0.0, 1.0),
    "beta_factor": (0.05, 1.0),
    "delta_min_s": (0.0, 5.0),
    "gamma_squeeze_s": (0.0, 2.0),
    "smoothing_s": (0.0, 0.2),
    "min_contrast": (1.0, 20.0),
    "noise_k": (0.0, 20.0),
    "noise_percentile": (0.0, 99.0),
    "signal_percentile": (1.0, 100.0),
}

#: Units shown beside each parameter.
UNITS: dict[str, str] = {"delta_min_s": "s", "gamma_squeeze_s": "s", "smoothing_s": "s",
                         "noise_percentile": "%", "signal_percentile": "%", "noise_k": "σ"}


class ActionError(ContactViewerError):
    """A page's request that is malformed or not allowed (read-only); the message says why."""


class AnnotatePage:
    """The state behind the page: loading, ready (a tune session) or failed.

    Args:
        bag: the bag shown.
        label_path: its label file.
        timelines: the viewer's timelines the page may see, name -> ``timestamp`` (bag
            nanoseconds) or ``duration`` (nanoseconds from the bag's first message).
        clock: seconds, monotonic (tests pass their own).
    """

    def __init__(self, bag: Path, label_path: Path | None, *,
                 timelines: Mapping[str, str] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bag = Path(bag)
        self.label_path = label_path
        self.timelines = dict(timelines or {})
        self.phase = "loading"
        self.error: str | None = None
        self.read_only_reason: str | None = None
        self.session: TuningSession | None = None
        self.start_ns = 0
        self.last_message = f"reading {self.bag.name}…"
        self.last_latency_ms: float | None = None
        self.pages_seen: set[str] = set()
        self._editor: str | None = None
        self._editor_seen = 0.0
        self._clock = clock
        self._lock = threading.RLock()
        self._fetched_error = threading.Event()
        self._view: dict[str, Any] | None = None
        self._strip: StripData | None = None

    # -- phases ---------------------------------------------------------------------------

    def ready(self, session: TuningSession, *, read_only: str | None = None) -> None:
        """The bag is read: edit ``session`` (``read_only``: why no page may)."""
        with self._lock:
            self.session = session
            self._strip = StripData(session)
            self.label_path = session.label_path
            self.start_ns = int(session.timebase.to_ns(0.0))
            self.read_only_reason = read_only
            self.phase = "ready"
            self.last_message = "ready" if read_only is None else f"read-only: {read_only}"

    def view_only(self, view: Mapping[str, Any], reason: str) -> None:
        """The bag is read, nothing may be edited: show ``view`` (the page's ``intervals``,
        ``duration_s``, ``start_ns``, ``params``) and say ``reason``."""
        with self._lock:
            self._view = dict(view)
            self.start_ns = int(view.get("start_ns", 0))
            self.read_only_reason = reason
            self.phase = "ready"
            self.last_message = f"read-only: {reason}"

    def failed(self, message: str) -> None:
        """The bag cannot be shown: ``message`` goes on the page."""
        with self._lock:
            self.phase = "failed"
            self.error = message
            self.last_message = message

    def wait_error_seen(self, timeout_s: float) -> bool:
        """Wait until a page has fetched the failure; False after ``timeout_s`` seconds."""
        return self._fetched_error.wait(timeout_s)

    # -- requests -------------------------------------------------------------------------

    def state(self, page: str = "") -> dict[str, Any]:
        """The page's state as JSON-ready values (see the module docstring)."""
        with self._lock:
            if page:
                self._claim(page)
            out: dict[str, Any] = {
                "phase": self.phase, "bag": str(self.bag), "bag_name": self.bag.name,
                "label_path": str(self.label_path) if self.label_path else None,
                "error": self.error, "message": self.last_message,
                "latency_ms": self.last_latency_ms,
                "timelines": self.timelines, "start_ns": str(self.start_ns),
                "edits": list(EDITS), "classes": list(CLASSES), "presets": list(PRESETS),
                "colors": {c: "#{:02x}{:02x}{:02x}".format(*rgb) for c, rgb in CLASS_COLORS.items()},
            }
            if self.phase == "failed":
                self._fetched_error.set()
            editor = self._editor == page and bool(page)
            out["read_only"] = self.read_only_reason or (
                None if editor or self.phase != "ready"
                else "another page edits this bag (close it, or wait 10 s after it closes)")
            if self.session is not None:
                out.update(_session_state(self.session))
            elif self._view is not None:
                out.update(self._view)
                out["start_ns"] = str(self.start_ns)
            return out

    def act(self, page: str, action: Mapping[str, Any]) -> dict[str, Any]:
        """Run ``action`` for ``page``: ``{"ok", "message", "state"}``.

        Raises:
            ActionError: the request is malformed, or the page is read-only.
        """
        with self._lock:
            self._claim(page)
            if self.phase != "ready" or self.session is None:
                raise ActionError(f"nothing to edit: {self.last_message}")
            if self.read_only_reason:
                raise ActionError(f"read-only: {self.read_only_reason}")
            if self._editor != page:
                raise ActionError("read-only: another page edits this bag")
            try:
                message, change = _run(self.session, action)
                ok = True
            except ParameterError as err:
                message, change, ok = str(err), None, False
            except ActionError:  # a malformed request: the server answers 400
                raise
            except ContactViewerError as err:  # a save failed: the page must say so
                message, change, ok = f"error: {err}", None, False
            if change is not None:
                self.last_latency_ms = round(change.shown_ms, 2)
            self.last_message = message if ok else f"refused: {message}"
            return {"ok": ok, "message": message, "state": self.state(page),
                    "shown_ms": round(change.shown_ms, 2) if change else None,
                    "save_ms": round(change.save_ms, 2) if change else None}

    def strip(self) -> dict[str, Any] | None:
        """The editing strip's rows (``annotate.strip.StripData.payload``); None until the
        session is ready (and for a read-only view, which has no session)."""
        with self._lock:
            return self._strip.payload() if self._strip is not None else None

    def mel_png(self) -> bytes:
        """The strip's whole-bag mel image (PNG; empty without a session or audio)."""
        strip = self._strip  # computed once, outside the page's lock: edits go on meanwhile
        return strip.mel()[0] if strip is not None else b""

    def _claim(self, page: str) -> None:
        now = self._clock()
        self.pages_seen.add(page)
        if self._editor is None or self._editor == page or \
                now - self._editor_seen > EDITOR_TIMEOUT_S:
            self._editor = page
            self._editor_seen = now


def page_keys() -> dict[str, Any]:
    """The keys the page binds, from the table ``contact-viewer tune``'s terminal binds too
    (``session.tune_input``): ``actions``, key -> the action it sends (:meth:`AnnotatePage.act`'s;
    an ``edit`` names the edit, the page adds where), and ``nudges``, key -> seconds the time
    cursor moves. The server puts them in the page's configuration."""
    actions: dict[str, dict[str, Any]] = {}
    for key, command in TUNE_KEYS.items():
        op, *args = command.split()
        if op == "step":
            actions[key] = {"op": "step", "param": args[0], "direction": int(args[1])}
        elif op in EDITS:
            actions[key] = {"op": "edit", "name": op}
        else:
            actions[key] = {"op": op}
    return {"actions": actions, "nudges": dict(NUDGE_KEYS)}


def _field(action: Mapping[str, Any], key: str) -> float:
    """The field ``key`` of ``action``, a finite number (else the request is malformed)."""
    return finite_number(action.get(key), key, error=ActionError)


def _run(session: TuningSession, action: Mapping[str, Any]) -> tuple[str, TuneChange | None]:
    """Run one action on ``session``: (message, the change or None)."""
    op = action.get("op")
    change: TuneChange
    if op == "set":
        change = session.set_param(str(action.get("param")), _field(action, "value"))
    elif op == "step":
        change = session.step_param(str(action.get("param")), int(_field(action, "direction")))
    elif op == "preset":
        change = session.apply_preset(str(action.get("name")))
    elif op == "edit":
        name = str(action.get("name"))
        t_s = _field(action, "t")
        label = action.get("label")
        change = session.edit(name, t_s, label=str(label) if label else None)
    elif op == "move":  # an edge dragged in the strip: {"t": where it is, "to": where it goes}
        change = session.move_edge(_field(action, "t"), _field(action, "to"))
    elif op == "undo":
        change = session.undo()
    elif op == "redo":
        change = session.redo()
    elif op == "save":
        ms = session.save()
        return f"saved {session.label_path} ({ms:.0f} ms)", None
    else:
        raise ActionError(f"unknown action {op!r}; known: set, step, preset, edit, move, undo, "
                          "redo, save")
    text = change.what
    if change.warnings:
        text += " (" + "; ".join(change.warnings) + ")"
    return text, change


def _session_state(session: TuningSession) -> dict[str, Any]:
    from contact_viewer.viewer.tune import first_frame_s  # where the page's cursor opens

    params = session.params
    doc = session.doc
    edits = session.edits
    rows = []
    for name, step in STEPS.items():
        value = float(getattr(params, name))
        low, high = RANGES[name]
        rows.append({"name": name, "value": value, "min": min(low, value),
                     "max": max(high, value), "step": step, "unit": UNITS.get(name, "")})
    generation = session.generation
    return {
        "duration_s": float(session.duration_s),
        "open_s": first_frame_s(session.bag),
        "params": rows,
        "preset": doc.preset,
        "label": doc.label,
        "generation": generation.number,
        "t_contact": float(generation.t_contact),
        "t_non_contact": float(generation.t_non_contact),
        "intervals": [interval_json(s) for s in doc.segments],
        "history": len(doc.history),
        "can_undo": edits.can_undo, "can_redo": edits.can_redo,
        "saved": not edits.dirty,
        # What the audio was read as (recorder, clock, what a stamp marks, ...), as the
        # label file's ``reading`` records it; None when it could not be told.
        "reading": None if session.reading is None else session.reading.to_dict(),
    }

"""Threshold tuning and interval editing of one bag: the session model of ``contact-viewer tune``.

Commands in, intervals and thresholds out. A :class:`TuningSession` holds the signal the
segmentation runs on, the bag's label document (with undo and redo,
``labels.edits.EditSession``) and the segmentation of its parameters. Each change (a
parameter, a preset, an edit at a time, undo, redo) makes a new :class:`Generation`: the
intervals and thresholds shown from then on. The session tells its listeners (the viewer's
``viewer.generations.GenerationLogger``), then saves the label file atomically
(``BagSession.save_labels``: every change is on disk at once), and returns a
:class:`TuneChange`: what changed, the current and the previous generation.

No Rerun and no terminal I/O here: ``viewer.generations`` shows the generations,
``cli.tune_commands`` parses command lines, ``cli.tune_ui`` is the terminal.

Times are seconds from the bag's first message unless a name says otherwise; thresholds are
in the envelope's unit (RMS of the analysed signal, full scale 1).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.bag.open import check_path
from contact_viewer.errors import ParameterError, StreamError
from contact_viewer.labels.edits import EditSession, index_at
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.values import utc_now
from contact_viewer.segments.params import PRESETS, SegmentationParams, preset
from contact_viewer.segments.resegment import Resegmenter
from contact_viewer.segments.segment import Segment, SegmentationResult
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.change_words import describe_edit, describe_params
from contact_viewer.session.label_file import StoredLabels, current_user, read_bag_labels
from contact_viewer.session.settings import SessionSettings

#: Tunable parameters and the step of ``step PARAM +1|-1`` (in the parameter's unit).
STEPS: dict[str, float] = {
    "alpha_offset": 0.01,
    "beta_factor": 0.05,
    "delta_min_s": 0.05,
    "gamma_squeeze_s": 0.05,
    "smoothing_s": 0.005,
    "min_contrast": 0.5,
    "noise_k": 0.5,
    "noise_percentile": 1.0,
    "signal_percentile": 1.0,
}

#: Short names accepted for parameters (``set alpha 0.2``).
ALIASES: dict[str, str] = {
    "alpha": "alpha_offset", "beta": "beta_factor", "delta": "delta_min_s",
    "delta_min": "delta_min_s", "gamma": "gamma_squeeze_s", "gamma_squeeze": "gamma_squeeze_s",
    "smoothing": "smoothing_s", "contrast": "min_contrast", "noise": "noise_percentile",
    "signal": "signal_percentile",
}

#: Edits at a time: the name a user gives -> the ``EditSession`` operation.
EDITS: dict[str, str] = {
    "split": "split",
    "delete": "delete",
    "merge": "merge_next",
    "start": "set_start",
    "end": "set_end",
    "relabel": "relabel",
    "flip": "flip_contact",
}

#: What a change was: parameters (or a preset), an edit at a time, undo, redo.
ChangeKind = Literal["params", "edit", "undo", "redo"]

#: Timings kept in :class:`TuneStats` (the most recent).
_MAX_TIMINGS = 10_000


def resolve_param(name: str) -> str:
    """The full name of a tunable parameter from its name, short name or name without ``_s``.

    Raises:
        ParameterError: not a tunable parameter (the message lists them).
    """
    key = name.strip().lower().replace("-", "_")
    key = ALIASES.get(key, key)
    if key not in STEPS and key + "_s" in STEPS:
        key += "_s"
    if key not in STEPS:
        raise ParameterError(f"unknown or non-tunable parameter {name!r}; tunable: "
                             f"{', '.join(STEPS)}")
    return key


def params_from_dict(values: Mapping[str, Any], fallback: SegmentationParams) -> SegmentationParams:
    """Parameters from a label file's ``params`` (unknown keys ignored); ``fallback`` fills gaps.

    Raises:
        ParameterError: a value is out of range.
    """
    known = {f.name for f in dataclasses.fields(SegmentationParams)}
    return fallback.replace(**{k: v for k, v in values.items() if k in known})


def preset_name(params: SegmentationParams) -> str | None:
    """The preset ``params`` equal, or None for hand-tuned parameters."""
    return next((name for name, p in PRESETS.items() if p == params), None)


# -- what a session shows ---------------------------------------------------------------------


@dataclass(frozen=True)
class Generation:
    """One state of the session: what the viewer shows between two changes.

    Attributes:
        number: 0 for the state the session opened with, then one more per change (an undo
            makes a new generation too, equal in content to an earlier one).
        segments: the label document's intervals, seconds from the bag's first message.
        result: the segmentation of the document's parameters (thresholds, envelope; its
            own times are seconds from the audio's first sample).
    """

    number: int
    segments: tuple[Segment, ...]
    result: SegmentationResult

    @property
    def params(self) -> SegmentationParams:
        return self.result.params

    @property
    def t_contact(self) -> float:
        """T_contact, envelope units."""
        return self.result.t_contact

    @property
    def t_non_contact(self) -> float:
        """T_non-contact, envelope units."""
        return self.result.t_non_contact


@dataclass(frozen=True)
class TuneChange:
    """What one change did.

    Attributes:
        kind: parameters, an edit, undo or redo.
        what: one phrase in the user's words, times in seconds from the bag's start
            (``session.change_words``): ``alpha_offset 0.2 -> 0.3: thresholds
            T_contact 0.0213 -> 0.0301, T_non-contact 0.0107 -> 0.0151``, ``split leaf
            3.000-5.500 s at 4.000 s``, ``undid: relabel 4.000-5.500 s leaf -> twig``.
        current: the generation shown from now on.
        previous: the generation shown before the change.
        added: intervals of ``current`` that ``previous`` did not have.
        removed: intervals of ``previous`` that ``current`` does not have.
        warnings: what the segmentation noticed (parameter changes).
        shown_ms: milliseconds from the command to every listener done (the viewer showing
            the new generation), the save not included.
        save_ms: milliseconds the atomic save of the label file took.
    """

    kind: ChangeKind
    what: str
    current: Generation
    previous: Generation
    added: tuple[Segment, ...] = ()
    removed: tuple[Segment, ...] = ()
    warnings: tuple[str, ...] = ()
    shown_ms: float = 0.0
    save_ms: float = 0.0


#: Told every change before it is saved (the viewer shows it first).
Listener = Callable[[TuneChange], None]


@dataclass
class TuneStats:
    """Timings of the session, milliseconds: parameter change -> shown, and each save."""

    latencies_ms: list[float] = field(default_factory=list)
    save_ms: list[float] = field(default_factory=list)


# -- opening ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TuneOpening:
    """A bag's label file, read before the bag is (a corrupt or foreign file fails first).

    Attributes:
        bag: the bag.
        label_path: its label file (existing, or where a new one goes).
        stored: the document on disk, or None.
        settings: the session settings, with the file's parameters, preset and class.
        notes: what the user should read (unusable parameters in the file).
    """

    bag: Path
    label_path: Path
    stored: LabelFile | None
    settings: SessionSettings
    notes: tuple[str, ...] = ()

    @property
    def stored_labels(self) -> StoredLabels | None:
        """The file as loaded, for ``BagSession.open`` to check against its reading."""
        return StoredLabels(self.label_path, self.stored) if self.stored else None


def prepare_tuning(bag: Path, settings: SessionSettings | None = None) -> TuneOpening:
    """Find and read ``bag``'s label file; its parameters and class replace those of
    ``settings.analysis``.

    Raises:
        BagError: the bag is missing or not a bag.
        LabelFileError: the label file is corrupt, from a newer schema or of another bag
            (it is never overwritten).
    """
    bag = Path(bag)
    check_path(bag)
    settings = settings or SessionSettings()
    path, doc = read_bag_labels(bag, fingerprint(bag), settings.labels_dir)
    notes: list[str] = []
    if doc is not None:
        analysis = settings.analysis
        try:
            params = params_from_dict(doc.params, analysis.params)
        except ParameterError as err:
            params = analysis.params
            notes.append(f"{path}: its parameters are unusable ({err}); starting from the "
                         "command line's")
        settings = dataclasses.replace(settings, analysis=dataclasses.replace(
            analysis, params=params, preset=doc.preset, label=doc.label))
    return TuneOpening(bag, path, doc, settings, tuple(notes))


# -- the session ------------------------------------------------------------------------------


class TuningSession:
    """Threshold tuning and interval editing of one bag, every change saved at once.

    Args:
        bag: the bag, read with ``opening.settings`` and ``opening.stored_labels``
            (``BagSession.open``). Its label file, checked against this reading, is where
            tuning starts; when its automatic intervals were recomputed for this reading,
            the result is saved at once (the file holds what is shown); without a file, one
            is created from the automatic intervals.
        opening: the label file, read before the bag (:func:`prepare_tuning`).
        user: name recorded with each edit (default: the login name).
        clock: ISO-8601 UTC time of each edit (tests pass a fixed one).

    Raises:
        StreamError: the bag has no audio: there is nothing to tune.
        LabelFileError: the label file cannot be written.
    """

    def __init__(self, bag: BagSession, opening: TuneOpening, *, user: str | None = None,
                 clock: Callable[[], str] = utc_now) -> None:
        data = bag.data
        analysis = bag.analysis
        audio = data.audio
        if audio is None or analysis.segmentation is None:
            raise StreamError("the bag has no audio: there is nothing to tune", path=bag.path)
        self.bag = bag
        self.label_path = opening.label_path
        self.notes: list[str] = list(opening.notes)
        self.listeners: list[Listener] = []
        self.stats = TuneStats()
        self.sample_rate = float(audio.sample_rate)
        self.timebase = bag.timebase
        self.duration_s = data.duration_s
        self.reading = bag.reading
        self._base_params = opening.settings.analysis.params
        #: Segmentations of this signal: the envelope computed once per smoothing, not per
        #: change (``segments.resegment``), starting from the analysis's own.
        self.segmenter = Resegmenter(lambda: (b for _, b in analysis.analysed_blocks()),
                                     self.sample_rate, n_samples=audio.n_samples)
        doc: LabelFile
        checked = bag.labels
        #: What reading the bag, its analysis and its label file's check noticed (the
        #: caller's to print; taken before a save resets the bag's check).
        self.warnings: list[str] = list(bag.warnings)
        if checked is not None:
            doc = checked.doc
            if checked.recomputed:
                self._write(doc)  # the file holds what is shown
            n_manual = sum(s.source == "manual" for s in doc.segments)
            self.notes.append(f"labels from {self.label_path}: {len(doc.segments)} intervals, "
                              f"{n_manual} manual, {len(doc.history)} edits in its history")
        else:
            doc = bag.new_labels()
            self._write(doc)
            self.notes.append(f"created {self.label_path} from the automatic intervals")
        self._label = doc.label
        self.segmenter.keep_result(analysis.segmentation, label=self._label)
        self.edits = EditSession(doc, user or current_user(), clock=clock)
        self._generation = Generation(0, doc.segments, self._result(self.params))
        self._previous: Generation | None = None

    # -- state ----------------------------------------------------------------------------

    @property
    def signal(self) -> npt.NDArray[np.float32]:
        """The signal the segmentation runs on, float32: a new array each call (4 bytes a
        sample; the session itself reads it in blocks, never holding it whole)."""
        return self.bag.analysis.analysed

    @property
    def doc(self) -> LabelFile:
        """The current label document (as saved)."""
        return self.edits.doc

    @property
    def params(self) -> SegmentationParams:
        """The parameters of the current document."""
        return params_from_dict(self.doc.params, self._base_params)

    @property
    def generation(self) -> Generation:
        """What is shown now."""
        return self._generation

    @property
    def previous(self) -> Generation | None:
        """What was shown before the last change (None before the first)."""
        return self._previous

    @property
    def result(self) -> SegmentationResult:
        """The segmentation of the current parameters (times from the audio's first sample)."""
        return self._generation.result

    def interval_at(self, t_s: float) -> Segment | None:
        """The interval at ``t_s`` seconds (see ``labels.edits.index_at``), or None."""
        i = index_at(self.doc.segments, t_s)
        return self.doc.segments[i] if i is not None else None

    # -- changes --------------------------------------------------------------------------

    def set_param(self, name: str, value: float) -> TuneChange:
        """Set one parameter and re-segment (manual intervals are kept)."""
        return self.set_params({name: value})

    def set_params(self, changes: Mapping[str, float]) -> TuneChange:
        """Set several parameters at once (one undoable change).

        Raises:
            ParameterError: an unknown parameter, a value out of range, or nothing changes.
        """
        started = time.perf_counter()
        resolved = {resolve_param(k): v for k, v in changes.items()}
        new = self.params.replace(**resolved)  # ParameterError names the allowed range
        what = ", ".join(f"{k} = {getattr(new, k):g}" for k in resolved)
        return self._change_params(new, preset_name(new), what, started)

    def step_param(self, name: str, direction: int) -> TuneChange:
        """Change a parameter by ``direction`` steps of :data:`STEPS`."""
        started = time.perf_counter()
        key = resolve_param(name)
        value = round(float(getattr(self.params, key)) + direction * STEPS[key], 9)
        new = self.params.replace(**{key: value})
        return self._change_params(new, preset_name(new), f"{key} = {value:g}", started)

    def apply_preset(self, name: str) -> TuneChange:
        """Load a preset's parameters."""
        started = time.perf_counter()
        return self._change_params(preset(name), name, f"preset {name}", started)

    def edit(self, name: str, t_s: float, *, label: str | None = None) -> TuneChange:
        """Apply the edit ``name`` (a key of :data:`EDITS`) at ``t_s`` seconds.

        Raises:
            ParameterError: an unknown edit, ``relabel`` without a label, or nothing to act
                on at ``t_s`` (the message says why).
        """
        started = time.perf_counter()
        op = EDITS.get(name)
        if op is None:
            raise ParameterError(f"unknown edit {name!r}; known: {', '.join(EDITS)}")
        before = self.doc
        if op == "relabel":
            if not label:
                raise ParameterError("relabel needs a class")
            self.edits.apply(op, t=t_s, label=label)
        else:
            self.edits.apply(op, t=t_s)
        return self._commit("edit", self.describe(before, self.doc), started)

    def move_edge(self, t_s: float, to_s: float) -> TuneChange:
        """Move the edge at ``t_s`` to ``to_s`` seconds (``labels.edits.move_edge``)."""
        started, before = time.perf_counter(), self.doc
        self.edits.apply("move_edge", t=t_s, to=to_s)
        return self._commit("edit", self.describe(before, self.doc), started)

    def undo(self) -> TuneChange:
        """Undo the last change (parameters or edit). Raises ParameterError if none."""
        started = time.perf_counter()
        undone = self.doc
        self.edits.undo()
        return self._commit("undo", f"undid: {self.describe(self.doc, undone)}", started)

    def redo(self) -> TuneChange:
        """Redo the last undone change. Raises ParameterError if none."""
        started = time.perf_counter()
        before = self.doc
        self.edits.redo()
        return self._commit("redo", f"redid: {self.describe(before, self.doc)}", started)

    def describe(self, before: LabelFile, after: LabelFile) -> str:
        """The last edit of ``after`` (made on ``before``) in the user's words: an edit with
        the interval it acted on, a parameter change with the thresholds before and after
        (``session.change_words``)."""
        if not after.history:
            return "no change"
        edit = after.history[-1]
        if edit.op != "replace_auto":
            return describe_edit(edit, before.segments)
        old, new = (params_from_dict(d.params, self._base_params) for d in (before, after))
        loaded = edit.args.get("preset")  # the preset the new parameters equal, if any
        return describe_params(old, new, self._result(old), self._result(new),
                               preset=loaded if preset_name(new) == loaded else None)

    def save(self) -> float:
        """Save the label file now (every change is saved already); milliseconds it took."""
        started = time.perf_counter()
        self._write(self.doc)
        self.edits.mark_saved()
        ms = (time.perf_counter() - started) * 1e3
        _keep(self.stats.save_ms, ms)
        return ms

    # -- internals ------------------------------------------------------------------------

    def _change_params(self, new: SegmentationParams, preset_label: str | None, what: str,
                       started: float) -> TuneChange:
        if new == self.params:
            raise ParameterError(f"{what}: the parameters are unchanged")
        result = self._result(new)
        auto = self.timebase.segments_to_s(result.segments)
        before = self.doc
        self.edits.replace_auto(auto, new, preset_label, reading=self.reading)
        change = self._commit("params", self.describe(before, self.doc), started,
                              warnings=tuple(result.warnings))
        _keep(self.stats.latencies_ms, change.shown_ms)
        return change

    def _commit(self, kind: ChangeKind, what: str, started: float, *,
                warnings: tuple[str, ...] = ()) -> TuneChange:
        """A new generation from the current document: tell the listeners, then save."""
        previous = self._generation
        current = Generation(previous.number + 1, self.doc.segments, self._result(self.params))
        self._previous, self._generation = previous, current
        before, after = set(previous.segments), set(current.segments)
        change = TuneChange(kind, what, current, previous,
                            added=tuple(s for s in current.segments if s not in before),
                            removed=tuple(s for s in previous.segments if s not in after),
                            warnings=warnings)
        for listener in self.listeners:
            listener(change)
        shown_ms = (time.perf_counter() - started) * 1e3
        return dataclasses.replace(change, shown_ms=shown_ms, save_ms=self.save())

    def _write(self, doc: LabelFile) -> None:
        """Write ``doc`` as the label file (atomic, through the bag's session)."""
        written = self.bag.save_labels(doc)
        assert written == self.label_path, (written, self.label_path)

    def _result(self, params: SegmentationParams) -> SegmentationResult:
        return self.segmenter.segment(params, label=self._label)


def _keep(values: list[float], value: float) -> None:
    values.append(value)
    del values[:-_MAX_TIMINGS]

"""One bag as one object: read once, then its timebase, label file, analysis, force check,
window plan and a model's predictions, each computed on first use. No Rerun here.

Every command works on a :class:`BagSession` (``view`` logs one, ``segment`` writes its label
file, ``dataset`` / ``train`` / ``evaluate`` take its window plan), so what "the bag's
intervals" are is decided in one place (:attr:`BagSession.segments`): intervals a caller
gave (:meth:`BagSession.use_segments`), else the label file's, checked against this reading
of the audio (``label_file.check_labels``: recomputed when it was made from another
reading), else the automatic segmentation.

Times: bag nanoseconds, seconds from the bag's first message and audio samples convert
through :attr:`BagSession.timebase` only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import LabelFileError
from contact_viewer.segments.classes import CLASSES
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WindowRule
from contact_viewer.session.analysis import Analysis, ForceCheck, analyze, force_check
from contact_viewer.session.label_file import CheckedLabels, check_labels, find_label_file
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.timebase import Timebase
from contact_viewer.session.windows import (
    DEFAULT_MAX_FRAME_GAP_S,
    TruthSource,
    WindowPlan,
    plan_bag_windows,
)
from contact_viewer.streams.types import BagData

if TYPE_CHECKING:
    from contact_viewer.bag.fingerprint import Fingerprint
    from contact_viewer.bag.roles import StreamRoles
    from contact_viewer.labels.reading import Reading
    from contact_viewer.labels.schema import LabelFile
    from contact_viewer.session.label_file import StoredLabels
    from contact_viewer.streams.read import AudioSink, FrameSink


class SessionPredictions(Protocol):
    """What a model pass attaches to a session (``model.bagpass.BagPredictions`` is one)."""

    @property
    def classes(self) -> tuple[str, ...]: ...

    @property
    def predicted(self) -> list[str]: ...

    def centres_ns(self) -> npt.NDArray[np.int64]: ...


class BagSession:
    """One bag, read once (audio, force and frame times; frames streamed to a sink).

    Build one with :meth:`open` (reads the bag), or from a :class:`BagData` already read.

    Attributes:
        path: the bag.
        data: what reading it gave (no frames).
        settings: how it was read and is analysed.
        timebase: its ns <-> seconds <-> sample conversions.
        saves_labels: the command writes the checked label document back (``tune``,
            ``segment``); only the wording of the recomputation warning depends on it.
        predictions: a model's predictions over its windows, attached by the model pass
            (``model.bagpass.predict_session``), or None.
    """

    def __init__(self, data: BagData, settings: SessionSettings | None = None, *,
                 stored: LabelFile | None = None, label_path: Path | None = None,
                 label_warnings: Sequence[str] = (), saves_labels: bool = False) -> None:
        """A session over ``data``; ``stored`` / ``label_path``: the label file as already
        loaded (:meth:`open` loads it before reading the bag); else it is loaded on first
        use."""
        self.path = Path(data.path)
        self.data = data
        self.settings = settings or SessionSettings()
        self.timebase = Timebase.of(data)
        self.saves_labels = saves_labels
        self.predictions: SessionPredictions | None = None
        self._fingerprint: Fingerprint | None = None
        self._label_path = label_path
        self._stored = stored
        self._stored_loaded = stored is not None or self.settings.label_policy == "ignore"
        self._label_warnings = list(label_warnings)
        self._labels: CheckedLabels | None = None
        self._labels_checked = False
        self._analysis: Analysis | None = None
        self._force: ForceCheck | None = None
        self._force_done = False
        self._given: tuple[Segment, ...] | None = None

    # -- opening ----------------------------------------------------------------------------

    @classmethod
    def open(cls, path: Path, settings: SessionSettings | None = None, *,
             frame_sink: FrameSink | None = None, audio_sink: AudioSink | None = None,
             roles_sink: Callable[[StreamRoles], None] | None = None,
             start_sink: Callable[[int], None] | None = None,
             labels: StoredLabels | None = None, saves_labels: bool = False) -> BagSession:
        """Read ``path`` (one pass; see ``streams.read.read_bag`` for the sinks).

        The label file is found and loaded first (a JSON file), so under the ``use``
        policy a corrupt, foreign or newer one fails before the bag is read. ``labels``: the
        label file as the caller already loaded it (``tune`` reads its parameters first);
        it is used instead. ``saves_labels``: the command writes the checked document back.

        Raises:
            BagError, StreamError: the bag cannot be read.
            LabelFileError: (policy ``use``) its label file cannot be used.
        """
        from contact_viewer.bag.open import check_path
        from contact_viewer.streams.read import read_bag

        settings = settings or SessionSettings()
        path = Path(path)
        check_path(path)  # missing, empty or not a bag: BagError
        stored, label_path, notes = None, None, list[str]()
        fp = None
        if labels is not None:
            stored, label_path = labels.doc, labels.path
        elif settings.label_policy != "ignore":
            from contact_viewer.bag.fingerprint import fingerprint

            fp = fingerprint(path)
            stored, label_path, notes = _load_stored(path, fp, settings)
        data = read_bag(path, settings.read, frame_sink=frame_sink, audio_sink=audio_sink,
                        roles_sink=roles_sink, start_sink=start_sink)
        session = cls(data, settings, stored=stored, label_path=label_path,
                      label_warnings=notes, saves_labels=saves_labels)
        session._fingerprint = fp
        session._stored_loaded = True
        return session

    # -- identity and label file ------------------------------------------------------------

    @property
    def fingerprint(self) -> Fingerprint:
        """The bag's fingerprint (size and sampled hash), computed once."""
        if self._fingerprint is None:
            from contact_viewer.bag.fingerprint import fingerprint

            self._fingerprint = fingerprint(self.path)
        return self._fingerprint

    @property
    def label_file(self) -> Path:
        """The bag's label file: the existing one, else where a new one goes."""
        if self._label_path is None:
            self._label_path = find_label_file(self.path, self.settings.labels_dir)
        return self._label_path

    @property
    def stored_labels(self) -> LabelFile | None:
        """The label document as stored, or None (no file, policy ``ignore``, or policy
        ``fallback`` and the file cannot be used).

        Raises:
            LabelFileError: (policy ``use``) the file is corrupt, foreign or newer.
        """
        if not self._stored_loaded:
            self._stored, self._label_path, notes = _load_stored(self.path, self.fingerprint,
                                                                 self.settings)
            self._label_warnings += notes
            self._stored_loaded = True
        return self._stored

    @property
    def labels(self) -> CheckedLabels | None:
        """The label file as checked against this reading (``check_labels``), or None."""
        if not self._labels_checked:
            stored = self.stored_labels
            if stored is not None:
                self._labels = check_labels(self.label_file, stored, self.data,
                                            self.settings.analysis, analysis=self._analysis,
                                            saves=self.saves_labels)
            self._labels_checked = True
        return self._labels

    @property
    def reading(self) -> Reading | None:
        """How the audio was read (and denoised), as label files record it; None without
        audio."""
        from contact_viewer.session.label_file import reading_of

        return reading_of(self.data, self.settings.analysis)

    def save_labels(self, doc: LabelFile) -> Path:
        """Write ``doc`` as the bag's label file (atomic, the previous version kept as
        ``.bak``); the session's intervals follow it. Returns the path."""
        from contact_viewer.labels.store import save_labels

        path = self.label_file
        save_labels(path, doc)
        self._stored, self._stored_loaded = doc, True
        self._labels, self._labels_checked = None, False
        self._force_done = False
        return path

    def new_labels(self) -> LabelFile:
        """A fresh label document of the automatic intervals of this reading."""
        from contact_viewer.session.label_file import labels_from_analysis

        return labels_from_analysis(self.path, self.fingerprint, self.analysis,
                                    self.settings.analysis, self.data)

    # -- analysis and intervals -------------------------------------------------------------

    @property
    def analysis(self) -> Analysis:
        """Class, denoised audio and automatic segmentation (computed once)."""
        if self._analysis is None:
            self._analysis = analyze(self.data, self.settings.analysis)
        return self._analysis

    @property
    def analysed(self) -> bool:
        """Whether :attr:`analysis` has been computed."""
        return self._analysis is not None

    def use_segments(self, segments: Sequence[Segment]) -> None:
        """Take ``segments`` (seconds from the bag's first message) as the bag's intervals."""
        self._given = tuple(segments)
        self._force_done = False

    @property
    def truth_source(self) -> TruthSource:
        """Where :attr:`segments` come from."""
        if self._given is not None:
            return "given"
        return "label_file" if self.labels is not None else "segmentation"

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The bag's intervals, seconds from its first message (see the module docstring)."""
        if self._given is not None:
            return self._given
        labels = self.labels
        return labels.segments if labels is not None else self.analysis.segments

    @property
    def force(self) -> ForceCheck | None:
        """Force contact compared with :attr:`segments`, or None without force data."""
        if not self._force_done:  # the force contact once, the comparison per intervals
            self._force = force_check(self.data, self.segments, self.settings.force,
                                      contact=self._force)
            self._force_done = True
        return self._force

    @property
    def warnings(self) -> list[str]:
        """What reading, the label file and (when computed) the analysis noticed."""
        out = [*self.data.warnings, *self._label_warnings]
        if self._analysis is not None:
            out += self._analysis.warnings
        if self._labels is not None:
            out += self._labels.warnings
        return out

    # -- windows ----------------------------------------------------------------------------

    def window_plan(self, window_s: float, stride_s: float,
                    rule: WindowRule = DEFAULT_WINDOW_RULE, *,
                    classes: Sequence[str] | None = CLASSES,
                    max_frame_gap_s: float | None = DEFAULT_MAX_FRAME_GAP_S) -> WindowPlan:
        """Windows over the audio with their truth (from :attr:`segments` by ``rule``) and
        the primary camera's frame nearest each centre (see ``session.windows``).

        Raises:
            ParameterError: window or stride not > 0, or an unknown rule.
        """
        audio = self.data.audio
        duration = audio.duration_s if audio is not None and audio.n_samples else 0.0
        return plan_bag_windows(self.path, self.timebase, duration, self.segments,
                                self.truth_source, window_s=window_s, stride_s=stride_s,
                                rule=rule, classes=classes,
                                frame_times_ns=self.data.image_times_ns,
                                image_topic=self.data.image_topic,
                                max_frame_gap_s=max_frame_gap_s, read=self.settings.read)


def _load_stored(path: Path, fp: Fingerprint, settings: SessionSettings
                 ) -> tuple[LabelFile | None, Path | None, list[str]]:
    """(stored document or None, its path, warnings) under the settings' label policy."""
    from contact_viewer.labels.store import load_labels

    if settings.label_policy == "ignore":
        return None, None, []
    label_path = find_label_file(path, settings.labels_dir)
    try:
        return load_labels(label_path, expected_fingerprint=fp.to_dict()), label_path, []
    except LabelFileError as err:
        if settings.label_policy == "use":
            raise
        return None, label_path, [f"{err}; showing the automatic intervals (the file is left "
                                  "as it is)"]

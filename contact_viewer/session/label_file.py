"""A bag's label file: finding it, reading it safely, checking it against the current reading
of the audio, and making one from an analysis.

Every command goes through here, so "the label file wins when it exists" holds everywhere,
and so does its limit: a label file's automatic intervals were computed from one reading of
the audio (its ``reading``: sample coding, rate, channels, clock, stamp convention, decoded
duration, denoising). :func:`check_labels` compares it with the reading of the command that
uses the file (``view``, ``tune``, ``segment``, ``dataset``, ``train``, ``evaluate``); when
they differ the automatic intervals are recomputed for the current reading, the manual ones
kept, and a warning names the file and what changed (``rate 22050 -> 44100 Hz``). A file
that records no reading (schema 1) cannot be checked: it is used as it is, with a warning.
"""

from __future__ import annotations

import dataclasses
import getpass
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from contact_viewer.bag.fingerprint import Fingerprint
from contact_viewer.errors import ConfigError, ParameterError
from contact_viewer.fsio import file_digest
from contact_viewer.labels.reading import Reading
from contact_viewer.labels.schema import Edit, LabelFile
from contact_viewer.labels.store import default_label_path, default_labels_dir, label_path, load_labels
from contact_viewer.labels.values import utc_now
from contact_viewer.segments.params import ALGORITHM_VERSION, SegmentationParams
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import Analysis, AnalysisSettings, analyze, segment_signal
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.types import BagData
from contact_viewer.version import __version__

#: What :func:`check_labels` found: the readings agree; they differ (automatic intervals
#: recomputed); the file records no reading; or the bag has no audio to compare.
CheckStatus = Literal["same", "changed", "unknown", "no_audio"]


def find_label_file(bag: Path, labels_dir: Path | None = None) -> Path:
    """The label file of ``bag``: an existing one first, else where a new one goes.

    Looked for, in order: under ``labels_dir`` (when given), beside the bag, and in the
    default labels folder (used when the bag's folder is read-only).
    """
    candidates = ([label_path(bag, labels_dir)] if labels_dir is not None else []) + [
        label_path(bag), label_path(bag, default_labels_dir())]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    return label_path(bag, labels_dir) if labels_dir is not None else default_label_path(bag)


def read_bag_labels(bag: Path, fingerprint: Fingerprint, labels_dir: Path | None = None
                    ) -> tuple[Path, LabelFile | None]:
    """(path, document as stored or None). Raises LabelFileError for a corrupt or foreign
    file.

    This does not check the document against a reading of the bag: pass it to
    :func:`check_labels` once the bag is read.
    """
    path = find_label_file(bag, labels_dir)
    return path, load_labels(path, expected_fingerprint=fingerprint.to_dict())


def current_user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (containers)
        return "unknown"


def has_manual_edits(doc: LabelFile) -> bool:
    """Whether a person touched ``doc``: a manual interval or any history entry."""
    return bool(doc.history) or any(s.source == "manual" for s in doc.segments)


# -- the reading ------------------------------------------------------------------------------


def noise_ref_identity(path: Path) -> dict[str, str]:
    """``{"name": file name, "blake2b": 128-bit hex digest of its bytes}`` of a noise
    reference. Raises ConfigError naming the file when it cannot be read."""
    return {"name": Path(path).name,
            "blake2b": file_digest(path, what="noise reference", error=ConfigError)}


def reading_of(data: BagData, settings: AnalysisSettings | None = None) -> Reading | None:
    """How ``data``'s audio was decoded (and denoised by ``settings``); None without audio.

    Everything is taken from what the reader did (``AudioStream``), not from the options
    asked for: an ``AudioInfo`` in the bag overrides the fallback format options, and header
    stamps that could not be used fall back to receive times.
    """
    audio = data.audio
    if audio is None or audio.n_samples == 0:
        return None
    settings = settings or AnalysisSettings()
    mode = settings.denoise_mode
    ref = None
    if mode == "reference" and settings.noise_ref is not None:  # the only mode that uses it
        ref = noise_ref_identity(settings.noise_ref)
    return Reading(audio_topic=audio.topic, format=audio.format,
                   sample_rate_hz=int(audio.sample_rate), channels=audio.channels,
                   clock=audio.time_source, stamp=audio.stamp,
                   audio_offset_s=Timebase.of(data).audio_offset_s, duration_s=audio.duration_s,
                   denoise=mode, noise_ref=ref, recorder=audio.recorder)


# -- checking a label file against the reading ------------------------------------------------


@dataclass(frozen=True)
class CheckedLabels:
    """A label file as a command uses it, checked against the command's reading.

    Attributes:
        path: the label file.
        stored: the document as it is on disk.
        doc: the document for this reading: ``stored`` itself, or (``status == "changed"``)
            a copy whose automatic intervals were recomputed, manual ones kept, ``reading``
            set to the current one. Not written by :func:`check_labels`.
        reading: the current reading, or None without audio.
        status: see ``CheckStatus``.
        changes: what differs from the stored reading, one phrase each (``status ==
            "changed"``).
        warnings: what the command should print, each naming the file.
    """

    path: Path
    stored: LabelFile
    doc: LabelFile
    reading: Reading | None
    status: CheckStatus
    changes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The intervals to use, seconds from the bag's first message."""
        return self.doc.segments

    @property
    def recomputed(self) -> bool:
        """Whether the automatic intervals were recomputed (``doc`` differs from the file)."""
        return self.status == "changed"


def check_labels(path: Path, stored: LabelFile, data: BagData,
                 settings: AnalysisSettings | None = None, *, analysis: Analysis | None = None,
                 saves: bool = False) -> CheckedLabels:
    """Check a label file against the current reading of its bag; recompute if it differs.

    When the stored reading differs from ``data``'s (format, rate, channels, audio topic,
    clock, stamp convention, decoded duration, first-sample time, denoise mode or
    reference), the automatic intervals are recomputed from ``data`` with the file's
    parameters and class, every manual interval is kept (and wins where they overlap, see
    ``labels.edits.replace_auto_segments``), and when the file had manual edits the change
    is recorded in its history as a ``replace_auto`` edit. A file without a reading (schema
    1) is returned as it is, with a warning that it cannot be checked.

    Args:
        path: the label file (named in warnings).
        stored: its document, as loaded.
        data: the bag as read now.
        settings: the analysis settings now (denoise mode and reference; the segmentation
            parameters and class come from the file).
        analysis: ``analyze(data, settings)`` when the caller has it (its analysed signal
            is reused: the bag is not denoised twice); None computes what is needed.
        saves: the caller writes ``doc`` back (only changes the warning's wording).

    Raises:
        ConfigError: the noise reference cannot be read.
    """
    settings = settings or AnalysisSettings()
    path = Path(path)
    current = reading_of(data, settings)
    warnings: list[str] = []
    if current is None:
        return CheckedLabels(path, stored, stored, None, "no_audio")
    if stored.reading is None:
        imported = next((e for e in reversed(stored.history) if e.op == "import"), None)
        why = (f"its intervals were imported from {imported.args.get('file')}, not read from "
               "the audio" if imported is not None else
               f"a label file from before schema 2, written by {stored.created_by}")
        warnings.append(
            f"{path}: records no reading of the audio ({why}): its intervals cannot be "
            f"checked against this reading ({current.describe()}) and are used as they are")
        warnings += _outside_warnings(path, stored.segments, current)
        return CheckedLabels(path, stored, stored, current, "unknown", (), tuple(warnings))
    changes = tuple(stored.reading.changes_to(current))
    if not changes:
        return CheckedLabels(path, stored, stored, current, "same", (),
                             tuple(_outside_warnings(path, stored.segments, current)))
    doc = _recomputed(stored, data, settings, analysis, current, changes)
    n_manual = sum(s.source == "manual" for s in doc.segments)
    n_auto = len(doc.segments) - n_manual
    where = ("the file is updated" if saves else "the file is left as it is (`contact-viewer "
             "segment` with these options updates it)")
    warnings.append(
        f"{path}: made from another reading of the audio ({', '.join(changes)}): its automatic "
        f"intervals were recomputed for this reading ({n_auto} now), its {n_manual} manual "
        f"intervals kept as they were; {where}")
    warnings += _outside_warnings(path, doc.segments, current)
    return CheckedLabels(path, stored, doc, current, "changed", changes, tuple(warnings))


def _recomputed(stored: LabelFile, data: BagData, settings: AnalysisSettings,
                analysis: Analysis | None, current: Reading, changes: Sequence[str]
                ) -> LabelFile:
    """``stored`` with its automatic intervals recomputed from ``data`` (manual ones kept)."""
    from contact_viewer.labels.edits import replace_auto_segments

    try:
        params = settings.params.replace(**{k: v for k, v in stored.params.items()
                                            if k in SegmentationParams.__dataclass_fields__})
    except ParameterError:
        params = settings.params  # the file's parameters are out of range: the command's
    if analysis is None or analysis.segmentation is None:
        analysis = analyze(data, dataclasses.replace(settings, params=params,
                                                     label=stored.label))
    if (analysis.segmentation is not None and analysis.segmentation.params == params
            and analysis.label == stored.label):
        new_auto = analysis.segments
    else:
        assert data.audio is not None  # current is not None
        result = segment_signal(analysis, params, stored.label)
        new_auto = Timebase.of(data).segments_to_s(result.segments)
    segments = replace_auto_segments(stored.segments, new_auto,
                                     min_duration_s=params.delta_min_s)
    now = utc_now()
    history = stored.history
    if has_manual_edits(stored):
        # The history explains the intervals: this is one more change a reader should see.
        history = (*history, Edit("replace_auto", {
            "reason": "reading", "changes": list(changes), "preset": stored.preset,
            "params": params.to_dict()}, current_user(), now))
    return stored.replace(segments=segments, reading=current, params=params.to_dict(),
                          algorithm_version=ALGORITHM_VERSION, history=history, updated_at=now)


def _outside_warnings(path: Path, segments: Sequence[Segment], reading: Reading) -> list[str]:
    """A warning when intervals lie wholly outside the decoded audio."""
    lo, hi = reading.audio_offset_s, reading.audio_offset_s + reading.duration_s
    outside = [s for s in segments if s.end_s <= lo or s.start_s >= hi]
    if not outside:
        return []
    return [f"{path}: {len(outside)} of its {len(segments)} intervals lie outside the decoded "
            f"audio ({lo:.2f} to {hi:.2f} s from the bag's first message)"]


@dataclass(frozen=True)
class StoredLabels:
    """A label file as loaded, before the bag is read (``BagSession.open`` checks it once
    the bag is read).

    Attributes:
        path: the label file.
        doc: its document.
    """

    path: Path
    doc: LabelFile


# -- making one -------------------------------------------------------------------------------


def labels_from_analysis(bag: Path, fingerprint: Fingerprint, analysis: Analysis,
                         settings: AnalysisSettings, data: BagData) -> LabelFile:
    """A fresh label file holding the automatic intervals of ``analysis`` of ``data``
    (its reading recorded)."""
    now = utc_now()
    return LabelFile(
        bag_name=Path(bag).name,
        fingerprint=fingerprint.to_dict(),
        label=analysis.label,
        preset=settings.preset,
        params=settings.params.to_dict(),
        algorithm_version=ALGORITHM_VERSION,
        reading=reading_of(data, settings),
        segments=analysis.segments,
        created_by=f"{current_user()} (contact-viewer {__version__})",
        created_at=now,
        updated_at=now,
    )


# -- why nothing is labelled ------------------------------------------------------------------


def unlabelled_cause(segments: Sequence[Segment], reading: Reading | None, *,
                     window_s: float, classes: Sequence[str],
                     labels: CheckedLabels | None = None,
                     label_file: Path | None = None) -> str:
    """Why no window of a bag got a class from ``segments``, for an error message.

    Args:
        segments: the truth intervals used, seconds from the bag's first message.
        reading: the current reading (decoded duration and first-sample time), or None.
        window_s: the window length, seconds.
        classes: the classes a window can be (intervals of other labels label nothing).
        labels: the label file as checked, when the truth came from one.
        label_file: the label file's path, when ``labels`` is None but one was used.

    Returns:
        One sentence, e.g. ``no window is labelled: its 3 intervals (from the label file
        X) cover 0.0 s of the 12.3 s decoded audio; ...`` (the caller names the bag).
    """
    path = labels.path if labels is not None else label_file
    source = f"the label file {path}" if path is not None else "the automatic segmentation"
    head = "no window is labelled"
    if reading is None:
        return f"{head}: it has no decoded audio"
    lo, hi = reading.audio_offset_s, reading.audio_offset_s + reading.duration_s
    usable = [s for s in segments if s.label in classes]
    covered = sum(max(0.0, min(s.end_s, hi) - max(s.start_s, lo)) for s in usable)
    text = (f"{head}: its {len(segments)} intervals (from {source}) cover {covered:.1f} s of "
            f"the {reading.duration_s:.1f} s decoded audio")
    others = sorted({s.label for s in segments} - set(classes))
    if others:
        text += (f"; intervals labelled {', '.join(repr(o) for o in others)} are no class of "
                 f"the model ({', '.join(classes)})")
        if "unknown" in others:
            text += ": name the bag's class with --label"
    if labels is not None and labels.status == "unknown":
        text += ("; the label file records no reading, so it may have been made from another "
                 "reading of the audio (other --audio-rate / --audio-channels / "
                 "--audio-format or --clock): segment the bag again with the options that "
                 "fit (`contact-viewer segment`; `--force` if it has manual edits)")
    elif labels is not None and labels.status == "changed":
        text += (f"; the label file was made from another reading ({', '.join(labels.changes)})"
                 f" and its manual intervals were kept as they were")
    elif covered < window_s / 2 and not others:
        text += f", too little for a {window_s:g} s window"
    return text

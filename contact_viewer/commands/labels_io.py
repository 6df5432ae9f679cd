"""``labels export`` / ``labels import``: label files to and from other tools' formats.

:func:`export_label_files` writes the intervals of bags (their label file, or the automatic
intervals when a bag has none yet) or of label files as CSV, TSV, JSON, an Audacity label
track or a Praat TextGrid (``labels.formats``). :func:`import_label_file` reads such a file
back into a bag's label file: the imported intervals replace the file's intervals, become
``source="manual"`` and the import is recorded in its history (so ``segment`` keeps them).
Times are seconds from the bag's first message, except in an Audacity track exported
``with_audio``: that one is timed from the first sample of the WAV written beside it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError, ContactViewerError, LabelFileError
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.streams.options import ReadOptions
from contact_viewer.units import NS_PER_S

if TYPE_CHECKING:
    from contact_viewer.segments.segment import Segment

#: File suffix written per export format (``labels.formats.FORMATS``).
EXPORT_SUFFIXES = {"csv": ".csv", "tsv": ".tsv", "json": ".intervals.json",
                   "audacity": ".txt", "textgrid": ".TextGrid"}


# -- export -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class ExportSettings:
    """What ``labels export`` needs besides the inputs.

    Attributes:
        format: ``csv``, ``tsv``, ``json``, ``audacity`` or ``textgrid``; None = from the
            suffix of ``out`` (a file).
        out: None = the texts are returned only; a folder = ``out/NAME<suffix>`` per input
            (see :data:`EXPORT_SUFFIXES`); a file = the one input's text.
        out_is_dir: whether ``out`` is a folder; None = when it is an existing folder or
            there are several inputs.
        session: reading and segmentation of bags without a label file, and where label
            files are; its denoise settings also make the ``with_audio`` WAV.
        with_audio: (Audacity only, bags only, with ``out``) also write the bag's audio as
            decoded, all channels, float32 (denoised mono when the session denoises) as a
            WAV beside each label track (``OUT.txt`` -> ``OUT.wav``), and time that track
            from the WAV's first sample instead of the bag's first message.
    """

    format: str | None = None
    out: Path | None = None
    out_is_dir: bool | None = None
    session: BagSettings = field(default_factory=BagSettings)
    with_audio: bool = False


@dataclass(frozen=True)
class Exported:
    """One input's export.

    Attributes:
        input: the bag or label file exported.
        segments: its intervals, seconds from the bag's first message.
        origin: where they came from (the label file, or the automatic intervals).
        text: the exported text (with ``audio``: timed from the WAV's first sample).
        target: the file written, or None (no ``out``).
        audio: the WAV written beside it (``with_audio``), or None.
        audio_offset_s: seconds from the bag's first message to the WAV's first sample
            (a ``with_audio`` track's time t is ``t + audio_offset_s`` in the bag; 0 without).
    """

    input: Path
    segments: tuple[Segment, ...]
    origin: str
    text: str
    target: Path | None
    audio: Path | None = None
    audio_offset_s: float = 0.0


@dataclass
class ExportRun:
    """What ``labels export`` did: one :class:`Exported` per input that worked."""

    exported: list[Exported] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)

    @property
    def exit_status(self) -> int:
        return worst_status(self.failures)


def _is_label_file(path: Path) -> bool:
    from contact_viewer.labels.store import LABEL_SUFFIX

    return path.is_file() and (path.name.endswith(LABEL_SUFFIX) or path.suffix == ".json")


def bag_span_s(bag: Path) -> float | None:
    """Seconds from the bag's first to its last message, from its index (None if unknown)."""
    from typing import Any

    from contact_viewer.bag.open import open_bag
    from contact_viewer.errors import BagError

    try:
        with open_bag(bag) as opened:
            reader: Any = opened.reader
            return (int(reader.end_time) - int(reader.start_time)) / NS_PER_S
    except BagError:
        return None


def _intervals(path: Path, session: BagSettings, progress: Progress
               ) -> tuple[str, tuple[Segment, ...], float | None, str]:
    """(output name, intervals, recording length in s or None, origin) of one input."""
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.labels.store import LABEL_SUFFIX, label_name, load_labels
    from contact_viewer.session.label_file import read_bag_labels

    if _is_label_file(path):
        doc = load_labels(path, expected_fingerprint=None)
        assert doc is not None  # the file exists
        name = path.name.removesuffix(LABEL_SUFFIX).removesuffix(".json")
        return name, doc.segments, None, str(path)
    check_path(path)
    name = label_name(path).removesuffix(LABEL_SUFFIX)
    label_file, stored = read_bag_labels(path, fingerprint(path), session.labels_dir)
    if stored is not None:
        return name, stored.segments, bag_span_s(path), str(label_file)
    from contact_viewer.session.analysis import analyze
    from contact_viewer.streams.read import read_bag

    data = read_bag(path, session.read)
    analysis = analyze(data, session.analysis_for(path))
    for w in data.warnings + analysis.warnings:
        progress.warn(w)
    return (name, analysis.segments, data.duration_s,
            "automatic intervals (the bag has no label file yet)")


def export_label_files(inputs: Sequence[Path], settings: ExportSettings,
                       progress: Progress | None = None) -> ExportRun:
    """Export the intervals of each bag or label file.

    An input that fails is reported and listed in ``failures``; the others are exported.

    Raises:
        ConfigError: no format and none to be had from ``out``; several inputs and one file.
        OutputError: ``out`` cannot be written (before any input is read).
    """
    from contact_viewer.fsio import atomic_write_text, check_writable
    from contact_viewer.labels.formats import export_labels, format_from_path

    progress = progress or Progress()
    out = Path(settings.out) if settings.out is not None else None
    to_dir = settings.out_is_dir
    if to_dir is None:
        to_dir = out is not None and (out.is_dir() or len(inputs) > 1)
    if out is not None and not to_dir and len(inputs) > 1:
        raise ConfigError(f"{len(inputs)} inputs need an output folder, not the file {out}")
    fmt = settings.format
    if fmt is None:
        if out is None or to_dir:
            raise ConfigError("name the format with --format (csv, tsv, json, audacity, "
                              "textgrid)")
        fmt = format_from_path(out)
    if settings.with_audio and (fmt != "audacity" or out is None):
        raise ConfigError("--with-audio writes OUT.wav beside an Audacity label track: use "
                          "-f audacity -o OUT.txt (or -o DIR/)" if fmt == "audacity" else
                          f"--with-audio is for Audacity label tracks (-f audacity), not {fmt}")
    if out is not None:
        check_writable(out, folder=to_dir)  # before any input is read
    run = ExportRun()
    for path in inputs:
        path = Path(path)
        try:
            name, segments, duration, origin = _intervals(path, settings.session, progress)
            target = None
            if out is not None:
                target = out / (name + EXPORT_SUFFIXES[fmt]) if to_dir else out
            wav, offset, shown = None, 0.0, tuple(segments)
            if settings.with_audio:
                assert target is not None
                wav = target.with_suffix(".wav")
                offset, duration = write_bag_audio(path, wav, settings.session, progress)
                shown = audio_relative(segments, offset, path, progress)
            if duration is not None:  # never shorter than the intervals (export refuses that)
                duration = max(duration, shown[-1].end_s if shown else 0.0)
            text = export_labels(shown, fmt, duration_s=duration)
            if target is not None:
                atomic_write_text(target, text)
        except ContactViewerError as err:
            run.failures.append(progress.fail(path, err))
            continue
        run.exported.append(Exported(path, tuple(segments), origin, text, target, wav, offset))
    return run


def write_bag_audio(bag: Path, wav: Path, session: BagSettings, progress: Progress
                    ) -> tuple[float, float]:
    """Write ``bag``'s audio as decoded (all channels; the denoised mono signal when
    ``session`` denoises) to ``wav``, 32-bit float, atomically; returns (seconds from the
    bag's first message to its first sample, its length in seconds).

    Raises:
        LabelFileError: ``bag`` is a label file (it holds no audio).
        StreamError: the bag has no audio.
        OutputError: the WAV cannot be written.
    """
    import soundfile

    from contact_viewer.errors import OutputError, StreamError
    from contact_viewer.fsio import atomic_write_file
    from contact_viewer.session.analysis import analyze
    from contact_viewer.session.timebase import Timebase
    from contact_viewer.streams.read import read_bag

    if _is_label_file(bag):
        raise LabelFileError("a label file holds no audio: give the bag to export it "
                             "--with-audio", path=bag)
    data = read_bag(bag, session.read)
    if data.audio is None:
        raise StreamError("has no audio to write beside the labels (--with-audio)", path=bag)
    analysis = analyze(data, session.analysis_for(bag))
    for w in data.warnings + analysis.warnings:
        progress.warn(w)
    samples = analysis.denoised if analysis.denoised is not None else data.audio.samples
    rate = data.audio.sample_rate

    def write(tmp: Path) -> None:
        try:
            soundfile.write(str(tmp), samples, rate, subtype="FLOAT", format="WAV")
        except (RuntimeError, soundfile.SoundFileError) as err:
            raise OutputError(f"cannot be written: {err}", path=wav) from err

    atomic_write_file(wav, write)
    return Timebase.of(data).audio_offset_s, len(samples) / rate


def audio_offset_s(bag: Path, read: ReadOptions) -> float:
    """Seconds from ``bag``'s first message to its audio's first sample (StreamError when it
    has no audio)."""
    from contact_viewer.errors import StreamError
    from contact_viewer.session.timebase import Timebase
    from contact_viewer.streams.read import read_bag

    data = read_bag(bag, read)
    if data.audio is None:
        raise StreamError("has no audio to time the labels from (--with-audio)", path=bag)
    return Timebase.of(data).audio_offset_s


def audio_relative(segments: Sequence[Segment], offset_s: float, bag: Path,
                   progress: Progress) -> tuple[Segment, ...]:
    """Intervals timed from the bag's first message, timed from the first audio sample
    (``offset_s`` seconds after the bag's first message) instead; parts before the first
    sample are cut off, with a warning (parts after its last sample are kept)."""
    from contact_viewer.segments.segment import Segment

    shown = [s.shifted(-offset_s) for s in segments]
    before = [s for s in shown if s.start_s < 0]
    if before:
        progress.warn(f"{bag}: {len(before)} interval(s) start before the audio's first sample "
                      f"({offset_s:+.3f} s from the bag's start): cut at 0 s of the WAV")
    return tuple(s if s.start_s >= 0 else Segment(0.0, s.end_s, s.contact, s.label, s.source)
                 for s in shown if s.end_s > 0)


# -- import -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class ImportSettings:
    """What ``labels import`` needs besides the file and the bag.

    Attributes:
        format: the file's format; None = from its suffix (.csv, .tsv, .json, .txt =
            Audacity, .textgrid).
        label: the bag's class for a new label file and for intervals labelled ``contact``
            or left empty; None = the label file's, else from the bag's file name.
        labels_dir: folder of label files; None = beside the bag (or the default folder).
        preset: the preset recorded in a new label file.
        params: the parameters recorded in a new label file.
        user: the name recorded with the import; None = the login name.
        with_audio: ``file`` is timed from the first sample of the bag's audio (an Audacity
            track edited against the WAV ``labels export --with-audio`` wrote), not from the
            bag's first message: its times are moved by the audio's offset (the bag is read
            with ``read``).
        read: how the bag's audio is read for ``with_audio`` (rate, coding, clock, stamp).
    """

    format: str | None = None
    label: str | None = None
    labels_dir: Path | None = None
    preset: str = "paper"
    params: SegmentationParams = field(default_factory=SegmentationParams)
    user: str | None = None
    with_audio: bool = False
    read: ReadOptions = field(default_factory=ReadOptions)


@dataclass(frozen=True)
class ImportResult:
    """What ``labels import`` wrote.

    Attributes:
        bag: the bag.
        label_file: its label file, written.
        segments: the imported intervals, seconds from the bag's first message.
        format: the format read.
        replaced: intervals the label file held before (None: it was new).
        warnings: lines skipped, intervals past the bag's end.
    """

    bag: Path
    label_file: Path
    segments: tuple[Segment, ...]
    format: str
    replaced: int | None
    warnings: tuple[str, ...] = ()


def import_label_file(file: Path, bag: Path, settings: ImportSettings | None = None,
                      progress: Progress | None = None) -> ImportResult:
    """Replace the intervals of ``bag``'s label file by those in ``file`` (all manual).

    A missing label file is created from the bag's fingerprint and class; the write is
    atomic and the previous version kept as ``.bak``.

    Raises:
        BagError: the bag cannot be read.
        LabelFileError: ``file`` cannot be read or parsed; the bag's label file is corrupt,
            newer or another bag's, or ``tune`` / ``annotate`` edits it (nothing is written).
        OutputError: the label file (its folder) cannot be written (before any reading).
    """
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.fsio import check_writable
    from contact_viewer.labels.formats import format_from_path, import_labels
    from contact_viewer.labels.schema import Edit, LabelFile
    from contact_viewer.labels.store import save_labels
    from contact_viewer.labels.values import utc_now
    from contact_viewer.segments.classes import class_from_filename
    from contact_viewer.segments.params import ALGORITHM_VERSION
    from contact_viewer.session.edit_lock import take_edit_lock
    from contact_viewer.session.label_file import (
        current_user,
        find_label_file,
        read_bag_labels,
    )
    from contact_viewer.version import __version__

    settings = settings or ImportSettings()
    progress = progress or Progress()
    file, bag = Path(file), Path(bag)
    fmt = settings.format or format_from_path(file)
    check_path(bag)
    fp = fingerprint(bag)
    if settings.labels_dir is not None:  # the folder the user named, before any reading
        check_writable(settings.labels_dir, folder=True)
    target = check_writable(find_label_file(bag, settings.labels_dir))
    # One editor a label file: not while tune or annotate edits it (its next save would
    # undo the import).
    with take_edit_lock(target, "labels import"):
        # Raises LabelFileError for a corrupt, newer or foreign file: nothing is written.
        label_file, doc = read_bag_labels(bag, fp, settings.labels_dir)
        bag_label = settings.label or (doc.label if doc is not None else None) or \
            class_from_filename(bag) or "unknown"
        try:
            raw = file.read_bytes()
        except FileNotFoundError as err:
            raise LabelFileError("no such file", path=file) from err
        except OSError as err:
            raise LabelFileError(f"cannot be read: {err.strerror or err}", path=file) from err
        # Bytes: UTF-8, or UTF-16 as Praat saves a TextGrid with non-ASCII text.
        warnings: list[str] = []
        segments = import_labels(raw, fmt, bag_label=bag_label, path=file, warnings=warnings)
        offset = audio_offset_s(bag, settings.read) if settings.with_audio else None
        if offset is not None:
            segments = tuple(s.shifted(offset) for s in segments)
        span = bag_span_s(bag)
        if span is not None and segments and segments[-1].end_s > span + 0.5:
            warnings.append(f"{file}: the last interval ends at {segments[-1].end_s:.3f} s, "
                            f"after the bag's end ({span:.3f} s): is it the right bag?")
        for message in warnings:
            progress.warn(message)
        now = utc_now()
        user = settings.user or current_user()
        edit = Edit("import", {"file": file.name, "format": fmt, "intervals": len(segments),
                               "replaced": 0 if doc is None else len(doc.segments),
                               **({} if offset is None else {"audio_offset_s": round(offset, 6)})},
                    user, now)
        if doc is None:
            new = LabelFile(
                bag_name=bag.name, fingerprint=fp.to_dict(), label=bag_label,
                preset=settings.preset, params=settings.params.to_dict(),
                algorithm_version=ALGORITHM_VERSION, segments=segments, history=(edit,),
                created_by=f"{user} (contact-viewer {__version__})", created_at=now,
                updated_at=now)
        else:
            new = doc.replace(segments=segments, history=(*doc.history, edit), updated_at=now,
                              label=settings.label or doc.label)
        save_labels(label_file, new)
        return ImportResult(bag=bag, label_file=label_file, segments=tuple(segments), format=fmt,
                            replaced=None if doc is None else len(doc.segments),
                            warnings=tuple(warnings))

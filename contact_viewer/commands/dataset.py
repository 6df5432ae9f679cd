"""Training data from labelled bags: fixed windows of audio with the matching camera frame.

For every bag, fixed windows (``window_s`` long, every ``stride_s``) that get a class under
the window rule (``window_rule``: ``majority``, at least half of the window in one class, or
``inside``, all of it; counted per class, see ``segments.windows``) are cut, placed and
labelled by the bag's window plan (``BagSession.window_plan``, the one ``train`` and
``evaluate`` use) from the label file's intervals when the bag has one, else the automatic
ones. Each window gives

* ``audio/NAME_segment_I_window_K_{contact|ambient}.wav``: the window's audio, mono,
  resampled to 16 kHz (soxr), 16-bit PCM. When a noise reference is configured the whole
  recording is denoised once, before any window is cut (never twice, never when off);
* ``images/<same name>.jpg``: the primary camera's frame nearest the window's centre on
  the bag's clock (a compressed JPEG frame is copied byte for byte, raw frames are encoded
  at ``jpeg_quality``). No frame within ``max_image_gap_s`` of the centre (or no camera):
  the image column is left empty and a warning says so;
* a row of ``dataset.csv``: ``audio_file,image_file,category`` first (the authors' layout)
  then ``bag,embodiment,t_start_s,t_end_s,segment,source`` (and ``split`` when asked for).

``NAME`` is the bag's name without its suffix, plus ``-`` and 8 hex digits of its
fingerprint when two bags share a name. ``I`` indexes the bag's intervals, ``K`` the
window's place on the stride grid (``t = K * stride_s`` from the first audio sample).
``t_start_s`` / ``t_end_s`` are seconds from the bag's first message (the label file's time
base), ``segment`` is ``I`` (the interval of the window's class that overlaps it most) and
``source`` that interval's ``auto`` / ``manual``.

Frames are read in two passes so that no more than one frame is ever held: the first pass
reads audio, force and frame *times* only; the nearest frame of each window is found from
those times; the second pass streams frames through a sink that encodes and writes only
the wanted ones.

Everything is deterministic: the same bags and settings give a byte-identical manifest
(and identical WAVs), whatever the order the bags were named in.

Split (``split`` = fraction for validation): whole groups go to one side, so overlapping
windows of one recording never end up on both sides. A group is a bag (``group="bag"``)
or a specimen (``group="specimen"``, :func:`specimen_of`). The rule is
``session.split.split_groups``, the one ``train`` splits its validation with: stratified by
each group's contact class, groups shuffled with ``seed`` and moved to validation while
that brings the validation share of windows closer to ``split``; with two or more groups
each side gets at least one.

This module cuts the windows and writes their files; the manifest's rows and columns, the
split and the removal of an earlier dataset are in :mod:`.dataset_manifest`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from contact_viewer.commands.dataset_manifest import (
    MANIFEST,
    DatasetRow,
    assign_splits,
    manifest_text,
    remove_previous,
)
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ContactViewerError, ParameterError
from contact_viewer.fsio import atomic_write_text, check_writable
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES, WindowRule
from contact_viewer.session.analysis import AnalysisSettings
from contact_viewer.session.split import GROUPS, Group, specimen_of
from contact_viewer.session.windows import NO_FRAME
from contact_viewer.signals.resample import SampleWindows, resample_blocks
from contact_viewer.streams.frames import frame_jpeg
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.types import ImageFrame

if TYPE_CHECKING:
    from contact_viewer.commands.executor import ExecutorSettings
    from contact_viewer.commands.progress import Progress


@dataclass(frozen=True)
class DatasetSettings:
    """How windows are cut and split.

    Attributes:
        window_s: window length, seconds (> 0; the paper's 0.8).
        stride_s: hop between window starts, seconds (> 0).
        sample_rate: Hz of the written WAVs (the model's 16 kHz).
        split: fraction of windows wanted in validation, in (0, 1); None = no split.
        seed: seed of the split's shuffle.
        group: what is kept on one side of the split: ``bag`` or ``specimen``.
        jpeg_quality: JPEG quality for raw camera frames (1-95).
        max_image_gap_s: no image when the nearest frame is farther than this from the
            window's centre, seconds.
        window_rule: which windows are cut: ``majority`` or ``inside``.
    """

    window_s: float = 0.8
    stride_s: float = 0.4
    sample_rate: int = 16000
    split: float | None = None
    seed: int = 0
    group: Group = "bag"
    jpeg_quality: int = 90
    max_image_gap_s: float = 0.5
    window_rule: WindowRule = DEFAULT_WINDOW_RULE

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.window_s) and self.window_s > 0):
            problems.append(f"window_s={self.window_s!r} must be > 0 seconds")
        if not (math.isfinite(self.stride_s) and self.stride_s > 0):
            problems.append(f"stride_s={self.stride_s!r} must be > 0 seconds")
        if self.sample_rate <= 0:
            problems.append(f"sample_rate={self.sample_rate!r} must be > 0 Hz")
        if self.split is not None and not 0 < self.split < 1:
            problems.append(f"split={self.split!r} must be a fraction in (0, 1)")
        if self.group not in GROUPS:
            problems.append(f"group={self.group!r} must be bag or specimen")
        if self.window_rule not in WINDOW_RULES:
            problems.append(f"window_rule={self.window_rule!r} must be one of "
                            f"{', '.join(WINDOW_RULES)}")
        if not 1 <= self.jpeg_quality <= 95:
            problems.append(f"jpeg_quality={self.jpeg_quality!r} must be in [1, 95]")
        if not self.max_image_gap_s >= 0:
            problems.append(f"max_image_gap_s={self.max_image_gap_s!r} must be >= 0 seconds")
        if problems:
            raise ParameterError("; ".join(problems))


@dataclass
class BagWindows:
    """What :func:`export_bag` wrote for one bag.

    Attributes:
        bag: the bag.
        rows: its windows, by start time.
        intervals_from: ``label_file`` or ``analysis``.
        label_file: the label file used, or None.
        warnings: what reading, analysis and export noticed.
    """

    bag: Path
    rows: list[DatasetRow]
    intervals_from: str
    label_file: Path | None
    warnings: list[str] = field(default_factory=list)


@dataclass
class DatasetResult:
    """What :func:`build_dataset` did.

    Attributes:
        manifest: the written ``dataset.csv`` (None when nothing could be written).
        rows: every row, in manifest order.
        bags: the per-bag results of the bags that worked.
        errors: one-line messages and exit statuses of the bags that failed.
    """

    manifest: Path | None
    rows: list[DatasetRow]
    bags: list[BagWindows]
    errors: list[tuple[Path, str, int]] = field(default_factory=list)


def _bag_stem(bag: Path) -> str:
    from contact_viewer.labels.store import LABEL_SUFFIX, label_name

    return label_name(bag).removesuffix(LABEL_SUFFIX)


def export_bag(
    bag: Path,
    out_dir: Path,
    analysis_settings: AnalysisSettings,
    read: ReadOptions | None = None,
    settings: DatasetSettings | None = None,
    *,
    labels_dir: Path | None = None,
    name: str | None = None,
) -> BagWindows:
    """Cut one bag's windows into ``out_dir/audio`` and ``out_dir/images``.

    Args:
        bag: the bag.
        out_dir: the dataset folder.
        analysis_settings: segmentation (used when there is no label file), class and
            noise reference (denoising on when set).
        read: topics, fallback audio format and clock.
        settings: window, stride, sample rate, JPEG quality.
        labels_dir: folder of label files.
        name: base of the file names (default: the bag's name without suffix).

    Returns:
        The bag's rows (``split`` unset, ``group`` the bag's name).

    Raises:
        ContactViewerError: the bag cannot be read, or its label file is corrupt, foreign or
            newer (a dataset is never built from the automatic intervals behind the back of
            a label file that cannot be read).
    """
    import soundfile

    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.settings import SessionSettings

    settings = settings or DatasetSettings()
    bag = Path(bag)
    name = name or _bag_stem(bag)
    # Pass 1: no frames, only their times. A label file that cannot be used is an error.
    session = BagSession.open(bag, SessionSettings(read=read or ReadOptions(),
                                                   analysis=analysis_settings,
                                                   labels_dir=labels_dir))
    data = session.data
    analysis = session.analysis  # denoises once when a reference is set
    # Checked against this reading (reusing the analysis): recomputed when the file was
    # made from another one.
    doc = session.labels
    warnings = data.warnings + analysis.warnings + list(doc.warnings if doc else ())
    segments = session.segments
    result = BagWindows(bag, [], "label_file" if doc is not None else "analysis",
                        session.label_file if doc is not None else None, warnings)
    if data.audio is None or data.audio.n_samples == 0:
        warnings.append(f"{bag}: no audio, no windows")
        return result

    sr = settings.sample_rate
    # Resampled as it is read, each window cut when its samples are in (never the whole bag).
    audio = SampleWindows(resample_blocks((b for _, b in analysis.analysed_blocks()),
                                          data.audio.sample_rate, sr))
    plan = session.window_plan(settings.window_s, settings.stride_s, settings.window_rule,
                               max_frame_gap_s=settings.max_image_gap_s)
    labelled = plan.labelled
    windows = [plan.windows[i] for i in labelled]
    skipped = {s.label for s in segments} - {segments[w.segment].label for w in windows
                                             if w.segment is not None}
    if "unknown" in skipped:
        warnings.append(f"{bag}: intervals labelled 'unknown' give no windows (name the class "
                        "with --label)")
    # The nearest frame of every window, from the frame times alone (the session's rule).
    frame_of: list[int | None] = [None if t == NO_FRAME else int(t)
                                  for t in plan.frame_times_ns[labelled].tolist()]
    if data.image_times_ns.size and windows:
        far = frame_of.count(None)
        if far:
            warnings.append(f"{bag}: {far} windows have no frame within "
                            f"{settings.max_image_gap_s:g} s of their centre (no image)")
    elif windows:
        warnings.append(f"{bag}: no camera frames; windows have no image")

    audio_dir, image_dir = out_dir / "audio", out_dir / "images"
    audio_dir.mkdir(parents=True, exist_ok=True)
    image_dir.mkdir(parents=True, exist_ok=True)
    wanted: dict[int, list[Path]] = {}
    # The earliest sample a window from each one on needs (what the cutter keeps).
    firsts = np.minimum.accumulate([w.sample_range(sr)[0] for w in windows][::-1])[::-1]
    for k, (i, w) in enumerate(zip(labelled, windows, strict=True)):
        assert w.segment is not None and w.truth is not None  # labelled windows only
        seg = segments[w.segment]
        tag = AMBIENT if not seg.contact else "contact"
        stem = f"{name}_segment_{w.segment}_window_{w.index}_{tag}"
        start, stop = w.sample_range(sr)
        # A window ending at the last sample can end one 16 kHz sample after the resampled
        # audio (both ends are rounded): the cutter takes the window's length ending there.
        _, samples = audio.cut(start, stop, keep_from=int(firsts[k + 1]) if k + 1 < len(
            windows) else stop)
        soundfile.write(str(audio_dir / f"{stem}.wav"), np.clip(samples, -1.0, 1.0),
                        sr, subtype="PCM_16", format="WAV")
        image_file = ""
        t_frame = frame_of[k]
        if t_frame is not None:
            image_file = f"images/{stem}.jpg"
            wanted.setdefault(t_frame, []).append(out_dir / image_file)
        t_start_s, t_end_s = plan.bag_span_s(i)
        result.rows.append(DatasetRow(
            audio_file=f"audio/{stem}.wav", image_file=image_file, category=w.truth,
            bag=bag.name, embodiment=analysis.embodiment,
            t_start_s=round(t_start_s, 6), t_end_s=round(t_end_s, 6),
            segment=w.segment, source=seg.source, group=name, frame_ns=t_frame))

    # The audio is written: let it go before the second pass reads the bag again.
    del session, data, analysis, audio
    if wanted:
        quality = settings.jpeg_quality

        def write(t_ns: int, frame: ImageFrame) -> None:  # pass 2: only the wanted frames
            jpeg = frame_jpeg(frame, quality)
            for path in wanted[t_ns]:
                path.write_bytes(jpeg)

        missing_times = plan.stream_frames(write, labelled)
        if missing_times:  # frames pass 1 listed but pass 2 did not deliver (a damaged tail?)
            missing = {p.relative_to(out_dir).as_posix() for t in missing_times
                       for p in wanted[t]}
            result.rows = [replace(r, image_file="", frame_ns=None)
                           if r.image_file in missing else r for r in result.rows]
            warnings.append(f"{bag}: {len(missing_times)} frames were not found on the second "
                            "pass; their windows have no image")
    return result


def build_dataset(
    bags: Sequence[Path],
    out_dir: Path,
    analysis_settings: AnalysisSettings | Callable[[Path], AnalysisSettings],
    read: ReadOptions | None = None,
    settings: DatasetSettings | None = None,
    *,
    labels_dir: Path | None = None,
    overwrite: bool = False,
    on_bag: Callable[[Path, BagWindows | None, str | None], None] | None = None,
    executor: ExecutorSettings | None = None,
) -> DatasetResult:
    """Export every bag's windows and write ``out_dir/dataset.csv``.

    Args:
        bags: the bags (processed in sorted order, so naming order does not matter).
        out_dir: the dataset folder (created if missing).
        analysis_settings: the settings, or a function giving each bag's (its noise
            reference can depend on the embodiment).
        read: topics, fallback audio format and clock.
        settings: windows, split and image settings.
        labels_dir: folder of label files.
        overwrite: replace a dataset already in ``out_dir`` (the files its manifest lists
            are deleted first); without it an existing manifest is an error.
        on_bag: called after each bag with (bag, result or None, error message or None),
            in this process, in the order the bags finish.
        executor: where the bags are cut (``commands.executor``; default: one after the
            other in this process); the result is the same wherever they run.

    Returns:
        The result; a bag that fails is listed in ``errors`` and the others still go in.

    Raises:
        OutputError: ``out_dir`` cannot be written (before any bag is read).
        ContactViewerError: ``out_dir`` already holds a dataset and ``overwrite`` is off.
    """
    from contact_viewer.bag.fingerprint import fingerprint

    settings = settings or DatasetSettings()
    out_dir = check_writable(out_dir, folder=True)  # before any bag is read
    if (out_dir / MANIFEST).exists():
        if not overwrite:
            raise ContactViewerError(
                f"{MANIFEST} exists already: choose another --out folder or pass --overwrite",
                path=out_dir)
        remove_previous(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ordered = sorted({Path(b) for b in bags}, key=str)
    stems = [_bag_stem(b) for b in ordered]
    names: list[str] = []
    for bag, stem in zip(ordered, stems, strict=True):
        if stems.count(stem) > 1:
            with contextlib.suppress(OSError):  # an unreadable bag fails below, clearly
                stem = f"{stem}-{fingerprint(bag).sha[:8]}"
        names.append(stem)

    from contact_viewer.commands.executor import map_bags

    jobs = [_BagJob(bag, out_dir, analysis_settings(bag) if callable(analysis_settings)
                    else analysis_settings, read, settings, labels_dir, name)
            for bag, name in zip(ordered, names, strict=True)]

    def finished(i: int, outcome: tuple[BagWindows | None, str | None, int]) -> None:
        if on_bag is not None:
            on_bag(jobs[i].bag, outcome[0], outcome[1])

    result = DatasetResult(None, [], [])
    for job, (windows, message, code) in zip(
            jobs, map_bags(_export_job, jobs, executor, finished), strict=True):
        if windows is None:
            result.errors.append((job.bag, message or f"{job.bag}: failed", code))
            continue
        if settings.group == "specimen":
            windows.rows = [replace(r, group=specimen_of(job.bag)) for r in windows.rows]
        result.bags.append(windows)
        result.rows += windows.rows
    if settings.split is not None:
        result.rows = assign_splits(result.rows, settings.split, settings.seed)
    manifest = out_dir / MANIFEST
    atomic_write_text(manifest, manifest_text(result.rows, with_split=settings.split is not None))
    result.manifest = manifest
    return result


@dataclass(frozen=True)
class _BagJob:
    """The arguments of one :func:`export_bag` call (sent to a worker)."""

    bag: Path
    out_dir: Path
    analysis: AnalysisSettings
    read: ReadOptions | None
    settings: DatasetSettings
    labels_dir: Path | None
    name: str


def _export_job(job: _BagJob) -> tuple[BagWindows | None, str | None, int]:
    """One bag's windows, or (None, its one-line error, exit status)."""
    try:
        return (export_bag(job.bag, job.out_dir, job.analysis, job.read, job.settings,
                           labels_dir=job.labels_dir, name=job.name), None, 0)
    except ContactViewerError as err:
        return None, str(err) if err.path is not None else f"{job.bag}: {err}", err.exit_code


# -- the command ------------------------------------------------------------------------------

@dataclass(frozen=True)
class DatasetCommandSettings:
    """What ``contact-viewer dataset`` needs besides the bags.

    Attributes:
        out: the dataset folder.
        dataset: windows (s), split, image settings.
        session: reading, segmentation, noise references, label files.
        overwrite: replace a dataset already in ``out``.
        executor: where the bags are cut (``--executor``, ``--workers``, ``--scheduler``);
            None: one after the other in this process.
    """

    out: Path
    dataset: DatasetSettings = field(default_factory=DatasetSettings)
    session: BagSettings = field(default_factory=BagSettings)
    overwrite: bool = False
    executor: ExecutorSettings | None = None


def export_dataset(bags: Sequence[Path], settings: DatasetCommandSettings,
                   progress: Progress | None = None) -> DatasetResult:
    """The windows of ``bags`` (folders: every bag found in them) into ``settings.out``
    (:func:`build_dataset`); a line per bag to ``progress``. Folders holding no bag are in
    ``errors`` too.

    Raises:
        ContactViewerError: ``out`` already holds a dataset and ``overwrite`` is off.
    """
    from collections import Counter

    from contact_viewer.commands.common import discover
    from contact_viewer.commands.progress import Progress

    progress = progress or Progress()
    found, failures = discover(bags, progress)

    def on_bag(bag: Path, windows: BagWindows | None, error: str | None) -> None:
        if windows is None:
            progress.error(error or f"{bag}: failed")
            progress.advance(str(bag), "error")
            return
        for w in windows.warnings:
            progress.warn(w)
        counts = Counter(r.category for r in windows.rows)
        what = ", ".join(f"{n} {c}" for c, n in sorted(counts.items())) or "no windows"
        progress.note(f"{bag}: {what} (intervals from "
                      f"{windows.label_file or 'the automatic segmentation'})")
        progress.advance(str(bag), f"{len(windows.rows)} windows")

    session = settings.session
    progress.begin(len(found), "dataset")
    try:
        result = build_dataset(found, settings.out, session.analysis_for, session.read,
                               settings.dataset, labels_dir=session.labels_dir,
                               overwrite=settings.overwrite, on_bag=on_bag,
                               executor=settings.executor)
    finally:
        progress.close()
    result.errors[:0] = [(f.path, f.message, f.exit_code) for f in failures]
    return result

"""The main job: one bag into one Rerun recording, streamed while the bag is read."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import rerun as rr

from contact_viewer.bag.roles import StreamRoles
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import Analysis, AnalysisSettings, ForceCheck, analyze, force_check
from contact_viewer.signals.spectrogram import mel_spectrogram
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import BagData
from contact_viewer.viewer import log, paths
from contact_viewer.viewer.info import info_markdown

if TYPE_CHECKING:
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.session.label_file import CheckedLabels, StoredLabels
    from contact_viewer.viewer.predictions import ModelHook


@dataclass(frozen=True)
class ViewSettings:
    """How to read, analyse and show one bag.

    Attributes:
        read: topics, fallback audio format, clock.
        analysis: segmentation parameters, class label, noise reference.
        raw_images: log raw frames uncompressed instead of JPEG.
        segments: intervals to show instead of the automatic ones, as they are.
        labels: the bag's label file: its intervals are shown instead of the automatic
            ones once checked against this reading of the audio (``check_labels``:
            recomputed when the file was made from another reading).
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    raw_images: bool = False
    segments: tuple[Segment, ...] | None = None
    labels: StoredLabels | None = None


@dataclass
class BagView:
    """What was logged: the decoded data and its analysis (and a model's predictions), and
    the label file as checked (its ``warnings`` are the caller's to print)."""

    data: BagData
    analysis: Analysis
    frames_logged: int
    force: ForceCheck | None = None
    predictions: BagPredictions | None = None
    labels: CheckedLabels | None = None


def log_bag(path: Path, rec: rr.RecordingStream, settings: ViewSettings | None = None, *,
            on_roles: Callable[[StreamRoles], None] | None = None,
            model: ModelHook | None = None) -> BagView:
    """Read ``path`` and log every stream, the analysis and the info panel into ``rec``.

    Camera frames and audio are logged while the bag is read (a long bag shows its first
    seconds early); envelope, thresholds, intervals, spectrograms and force follow.
    ``on_roles`` is told the chosen topics before the pass (the CLI sends its layout then).
    With ``model``, its predictions follow (``viewer.predictions``), the shown intervals
    being the truth.
    """
    settings = settings or ViewSettings()
    log.log_styles(rec)
    frames = log.FrameLogger(rec, raw=settings.raw_images)

    def audio_block(first: int, block: npt.NDArray[np.float32], sample_rate: int, t0_ns: int) -> None:
        log.log_audio_block(rec, first, block, sample_rate, t0_ns)

    try:
        data = read_bag(path, settings.read, frame_sink=frames, audio_sink=audio_block,
                        roles_sink=on_roles)
    finally:
        frames.close()
    analysis = analyze(data, settings.analysis)
    segments = settings.segments if settings.segments is not None else analysis.segments
    checked = None
    if settings.labels is not None:
        checked = settings.labels.check(data, settings.analysis, analysis=analysis)
        segments = checked.segments
    audio = data.audio
    if audio is not None and analysis.segmentation is not None:
        if analysis.denoised is not None:
            log.log_audio_block(rec, 0, analysis.denoised, audio.sample_rate, audio.t0_ns,
                                entity=paths.AUDIO_DENOISED)
        log.log_envelope(rec, analysis.segmentation, audio.t0_ns)
        log.log_mel(rec, mel_spectrogram(analysis.mono, audio.sample_rate), audio.t0_ns)
        log.log_audio_clip(rec, analysis.mono, audio.sample_rate, audio.t0_ns, data.start_ns)
    log.log_segments(rec, segments, data.start_ns)
    check = None
    if data.wrench is not None:
        log.log_force(rec, data.wrench)
        check = force_check(data, segments)
    if check is not None:
        log.log_force_lanes(rec, check.intervals, check.disagreement, data.start_ns,
                            analysis.label)
    log.log_info(rec, info_markdown(data, analysis, segments, check))
    view = BagView(data=data, analysis=analysis, frames_logged=frames.count, force=check,
                   labels=checked)
    if model is not None:
        from contact_viewer.viewer.predictions import log_model_pass

        view.predictions = log_model_pass(rec, view, segments, settings, model)
    return view

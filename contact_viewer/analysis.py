"""From decoded streams to what the viewer and the exports show: class, denoised audio, segments.

No Rerun here: ``contact-viewer segment`` and notebooks use this directly.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.classes import class_from_filename
from contact_viewer.segments.force import Disagreement
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio
from contact_viewer.streams.types import BagData

UNKNOWN = "unknown"


def embodiment_from_filename(path: Path) -> str:
    """``robot`` when the file name says so (``umass_tree1_robot_leaf2.bag``), else ``probe``."""
    return "robot" if re.search("robot", Path(path).name, re.IGNORECASE) else "probe"


@dataclass(frozen=True)
class AnalysisSettings:
    """What the analysis of one bag needs besides the bag.

    Attributes:
        params: segmentation parameters.
        preset: the preset they started from (for the record).
        label: class override (``--label``); None = from the file name.
        noise_ref: noise reference WAV; None = no denoising.
    """

    params: SegmentationParams = field(default_factory=SegmentationParams)
    preset: str | None = "paper"
    label: str | None = None
    noise_ref: Path | None = None


@dataclass
class Analysis:
    """Results for one bag; every time in seconds from the bag's first message.

    Attributes:
        label: the bag's class.
        embodiment: ``probe`` or ``robot``.
        mono: mono mix of the audio (empty without audio).
        denoised: the denoised mono signal, or None when denoising is off.
        segmentation: the segmentation result (its own times are from the first sample).
        segments: the intervals, shifted to seconds from the bag's first message.
        warnings: what the analysis noticed.
    """

    label: str
    embodiment: str
    mono: npt.NDArray[np.float32]
    denoised: npt.NDArray[np.float32] | None
    segmentation: SegmentationResult | None
    segments: tuple[Segment, ...]
    warnings: list[str] = field(default_factory=list)

    @property
    def analysed(self) -> npt.NDArray[np.float32]:
        """The signal the segmentation ran on (denoised when denoising is on)."""
        return self.denoised if self.denoised is not None else self.mono


def analyze(data: BagData, settings: AnalysisSettings | None = None) -> Analysis:
    """Class label, optional denoise, and segmentation of a bag's audio."""
    settings = settings or AnalysisSettings()
    warnings: list[str] = []
    label = settings.label or class_from_filename(data.path)
    if label is None:
        label = UNKNOWN
        warnings.append(f"{data.path}: no class (leaf, twig, trunk, ambient) in the file name; "
                        "contact intervals are labelled 'unknown' (use --label)")
    embodiment = embodiment_from_filename(data.path)
    if data.audio is None or data.audio.n_samples == 0:
        return Analysis(label, embodiment, np.zeros(0, np.float32), None, None, (), warnings)
    mono = data.audio.mono
    denoised = None
    if settings.noise_ref is not None:
        from contact_viewer.signals.denoise import denoise, load_noise_reference

        noise = load_noise_reference(settings.noise_ref, data.audio.sample_rate)
        denoised = denoise(mono, data.audio.sample_rate, noise)
    signal = denoised if denoised is not None else mono
    result = segment_audio(signal, data.audio.sample_rate, params=settings.params, label=label)
    warnings += [f"{data.path}: {w}" for w in result.warnings]
    offset = data.audio_offset_s
    segments = tuple(s.shifted(offset) for s in result.segments)
    return Analysis(label, embodiment, mono, denoised, result, segments, warnings)


@dataclass(frozen=True)
class ForceCheck:
    """Contact seen by the force sensor, as a second opinion on the audio segmentation.

    Attributes:
        intervals: force contact ``(start_s, end_s)``, seconds from the bag's first message.
        disagreement: where exactly one of force and audio says contact.
    """

    intervals: tuple[tuple[float, float], ...]
    disagreement: Disagreement


def force_second_opinion(data: BagData, segments: Sequence[Segment], *,
                         threshold_n: float | None = None) -> ForceCheck:
    """Detect contact from |F| and compare it with the audio contact intervals.

    The paper verified its audio annotation with force; ``threshold_n`` None picks the
    threshold from the bag itself (see ``segments.force.force_contact``).
    """
    from contact_viewer.segments.force import disagreement, force_contact

    assert data.wrench is not None
    t_s = data.to_seconds(data.wrench.t_ns)
    intervals = force_contact(t_s, data.wrench.values[:, :3], threshold_n=threshold_n)
    span = (0.0, max(data.duration_s, float(t_s[-1]) if t_s.size else 0.0))
    return ForceCheck(intervals, disagreement(segments, intervals, span=span))

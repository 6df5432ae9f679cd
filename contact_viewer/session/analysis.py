"""From decoded streams to what the viewer and the exports show: class, denoised audio, segments.

No Rerun here: ``contact-viewer segment`` and notebooks use this directly.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ConfigError
from contact_viewer.segments.classes import class_from_filename
from contact_viewer.segments.force import (
    Disagreement,
    disagreement,
    force_contact,
    force_magnitude,
    force_threshold,
)
from contact_viewer.segments.intervals import Interval
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio
from contact_viewer.session.timebase import Timebase
from contact_viewer.signals.denoise import DENOISE_MODES, DenoiseMode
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
        noise_ref: noise reference WAV (the embodiment's noise alone), or None.
        denoise: ``"reference"`` (spectral gating against ``noise_ref``'s spectrum),
            ``"adaptive"`` (noisereduce non-stationary, no reference) or ``"off"``. Left
            None it becomes ``"reference"`` when ``noise_ref`` is set, else ``"off"``; after
            construction it is always one of the three. ``"reference"`` without a
            ``noise_ref`` is a ConfigError.
    """

    params: SegmentationParams = field(default_factory=SegmentationParams)
    preset: str | None = "paper"
    label: str | None = None
    noise_ref: Path | None = None
    denoise: DenoiseMode | None = None

    def __post_init__(self) -> None:
        if self.denoise is None:
            object.__setattr__(self, "denoise", "reference" if self.noise_ref else "off")
        if self.denoise not in DENOISE_MODES:
            raise ConfigError(f"unknown denoise mode {self.denoise!r}; known: "
                              f"{', '.join(DENOISE_MODES)}")
        if self.denoise == "reference" and self.noise_ref is None:
            raise ConfigError("denoise mode 'reference' needs a noise reference (--noise-ref "
                              "WAV, or the bag's embodiment under [denoise] in the config)")

    @property
    def denoise_mode(self) -> DenoiseMode:
        """The resolved mode: ``off``, ``reference`` or ``adaptive``."""
        return self.denoise or "off"


@dataclass
class Analysis:
    """Results for one bag; every time in seconds from the bag's first message.

    Attributes:
        label: the bag's class.
        embodiment: ``probe`` or ``robot``.
        mono: mono mix of the audio (empty without audio).
        denoised: the denoised mono signal, or None when denoising is off.
        denoise: the mode that made ``denoised`` (``off``, ``reference``, ``adaptive``).
        noise_ref: the reference WAV ``denoised`` was gated against (``reference`` mode).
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
    denoise: DenoiseMode = "off"
    noise_ref: Path | None = None

    @property
    def denoise_text(self) -> str:
        """The denoise mode in words: ``reference (FILE)``, ``adaptive (no reference)``, ``off``."""
        if self.denoise == "reference":
            return f"reference ({self.noise_ref.name if self.noise_ref else '?'})"
        return "adaptive (no reference)" if self.denoise == "adaptive" else "off"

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
    mode = settings.denoise_mode
    if mode != "off":
        from contact_viewer.signals.denoise import denoise, load_noise_reference

        sr = data.audio.sample_rate
        noise = None
        if mode == "reference" and settings.noise_ref is not None:
            noise = load_noise_reference(settings.noise_ref, sr)
        denoised = denoise(mono, sr, noise, mode=mode)
    signal = denoised if denoised is not None else mono
    result = segment_audio(signal, data.audio.sample_rate, params=settings.params, label=label)
    warnings += [f"{data.path}: {w}" for w in result.warnings]
    segments = Timebase.of(data).segments_to_s(result.segments)
    return Analysis(label, embodiment, mono, denoised, result, segments, warnings, mode,
                    settings.noise_ref if mode == "reference" else None)


#: Force / audio disagreements shorter than this, seconds, are slivers at contact edges.
DEFAULT_MIN_DISAGREEMENT_S = 0.2


@dataclass(frozen=True)
class ForceSettings:
    """How force contact is found and compared with audio contact.

    Attributes:
        threshold_n: contact when the bias-free force magnitude exceeds this, N; None
            chooses it from the data (median + 5 MAD, at least 0.2 N).
        min_disagreement_s: disagreements shorter than this, seconds, are ignored.
    """

    threshold_n: float | None = None
    min_disagreement_s: float = DEFAULT_MIN_DISAGREEMENT_S


@dataclass(frozen=True)
class ForceCheck:
    """Force contact of one bag and where it disagrees with the audio intervals.

    Attributes:
        threshold_n: the threshold used, N (given or automatic).
        intervals: force contact, ``(start_s, end_s)`` seconds from the bag's first message.
        disagreement: the comparison with the audio contact intervals.
        topic: the force-torque topic.
    """

    threshold_n: float
    intervals: tuple[Interval, ...]
    disagreement: Disagreement
    topic: str = ""

    @property
    def disagreement_s(self) -> float:
        """Seconds where exactly one of audio and force says contact."""
        return self.disagreement.seconds

    def to_dict(self) -> dict[str, Any]:
        """The ``"force"`` object of ``contact-viewer segment --json``."""
        return {
            "threshold_n": round(self.threshold_n, 6),
            "intervals": [[round(s, 6), round(e, 6)] for s, e in self.intervals],
            "disagreement_s": round(self.disagreement.seconds, 6),
            "disagreements": [{"start_s": round(s, 6), "end_s": round(e, 6), "kind": kind}
                              for s, e, kind in self.disagreement.intervals],
        }


def force_check(data: BagData, segments: Sequence[Segment],
                settings: ForceSettings | None = None, *,
                contact: ForceCheck | None = None) -> ForceCheck | None:
    """Force contact of ``data`` compared with the audio contact ``segments``.

    Args:
        data: the bag's streams (its ``wrench`` is used; frames are not needed).
        segments: audio intervals, seconds from the bag's first message.
        settings: threshold and minimum disagreement.
        contact: an earlier check of the same ``data`` and ``settings``: its threshold and
            force contact are taken (they do not depend on ``segments``), only the
            comparison is made again.

    Returns:
        None when the bag has no force-torque samples. The comparison covers the time where
        both audio and force have data (all of the force when the bag has no audio).
    """
    settings = settings or ForceSettings()
    wrench = data.wrench
    if wrench is None or wrench.t_ns.size == 0:
        return None
    tb = Timebase.of(data)
    t_s = tb.to_s(wrench.t_ns)
    if contact is not None:
        threshold, intervals = contact.threshold_n, contact.intervals
    else:
        force_n = wrench.values[:, :3]
        given = settings.threshold_n
        threshold = force_threshold(force_magnitude(force_n)) if given is None else given
        intervals = force_contact(t_s, force_n, threshold_n=threshold)
    lo, hi = float(t_s[0]), float(t_s[-1])
    if data.audio is not None and data.audio.n_samples:
        lo = max(lo, tb.audio_offset_s)
        hi = min(hi, tb.sample_to_s(data.audio.n_samples))  # just after the last sample
    hi = max(hi, lo)
    dis = disagreement(segments, intervals, span=(lo, hi),
                       min_duration_s=settings.min_disagreement_s)
    return ForceCheck(float(threshold), intervals, dis, wrench.topic)

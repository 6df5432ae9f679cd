"""From decoded streams to what the viewer and the exports show: class, denoised audio, segments.

No Rerun here: ``contact-viewer segment`` and notebooks use this directly.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_envelope
from contact_viewer.session.timebase import Timebase
from contact_viewer.signals.denoise import DENOISE_MODES, DenoiseMode
from contact_viewer.signals.envelope import smoothed_envelope_blocks
from contact_viewer.streams.types import AUDIO_BLOCK_SAMPLES, AudioStream, BagData

if TYPE_CHECKING:
    from contact_viewer.signals.spectrogram import MelSpectrogram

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

    The audio is not copied: :attr:`mono` and :meth:`analysed_blocks` read the bag's
    compact samples (``AudioStream.stored``) when asked.

    Attributes:
        label: the bag's class.
        embodiment: ``probe`` or ``robot``.
        audio: the bag's audio (None without audio).
        denoised: the denoised mono signal, or None when denoising is off.
        segmentation: the segmentation result (its own times are from the first sample).
        segments: the intervals, shifted to seconds from the bag's first message.
        warnings: what the analysis noticed.
        denoise: the mode that made ``denoised`` (``off``, ``reference``, ``adaptive``).
        noise_ref: the reference WAV ``denoised`` was gated against (``reference`` mode).
        mel: the mono mix's mel spectrogram (``signals.spectrogram.mel_spectrogram``'s
            defaults) when computed: by ``analyze(..., with_mel=True)`` in the envelope's
            pass, or by :meth:`mel_spectrogram`.
    """

    label: str
    embodiment: str
    audio: AudioStream | None
    denoised: npt.NDArray[np.float32] | None
    segmentation: SegmentationResult | None
    segments: tuple[Segment, ...]
    warnings: list[str] = field(default_factory=list)
    denoise: DenoiseMode = "off"
    noise_ref: Path | None = None
    mel: MelSpectrogram | None = None

    @property
    def denoise_text(self) -> str:
        """The denoise mode in words: ``reference (FILE)``, ``adaptive (no reference)``, ``off``."""
        if self.denoise == "reference":
            return f"reference ({self.noise_ref.name if self.noise_ref else '?'})"
        return "adaptive (no reference)" if self.denoise == "adaptive" else "off"

    @property
    def mono(self) -> npt.NDArray[np.float32]:
        """Mono mix of the audio, float32, shape (n,) (empty without audio): a new array each
        call, 4 bytes a sample (prefer :meth:`analysed_blocks` on long bags)."""
        return self.audio.mono if self.audio is not None else np.zeros(0, np.float32)

    @property
    def analysed(self) -> npt.NDArray[np.float32]:
        """The signal the segmentation ran on (denoised when denoising is on)."""
        return self.denoised if self.denoised is not None else self.mono

    def analysed_blocks(self, block_samples: int = AUDIO_BLOCK_SAMPLES
                        ) -> Iterator[tuple[int, npt.NDArray[np.float32]]]:
        """:attr:`analysed` as (index of the first sample, float32 samples) in consecutive
        blocks, never the whole of it as a new array."""
        if self.denoised is not None:
            for start in range(0, self.denoised.size, block_samples):
                yield start, self.denoised[start:start + block_samples]
        elif self.audio is not None:
            yield from self.audio.mono_blocks(block_samples)

    def mel_spectrogram(self) -> MelSpectrogram:
        """:attr:`mel`, computed from the audio in blocks on first use."""
        if self.mel is None:
            from contact_viewer.signals.spectrogram import mel_spectrogram_blocks

            rate = self.audio.sample_rate if self.audio is not None else 1
            self.mel = mel_spectrogram_blocks(
                (b for _, b in self.audio.mono_blocks()) if self.audio is not None else [],
                rate)
        return self.mel


def segment_signal(analysis: Analysis, params: SegmentationParams, label: str,
                   *, also: Callable[[npt.NDArray[np.float32]], None] | None = None
                   ) -> SegmentationResult:
    """Segment the analysed signal of ``analysis`` under ``params``, its samples streamed in
    blocks (the same values as ``segment_audio(analysis.analysed, ...)``).

    Args:
        analysis: the bag's analysis (its audio, and denoised signal when denoising is on).
        params: segmentation parameters.
        label: the bag's class.
        also: given each block of the analysed signal too, in the same pass (e.g. a
            ``signals.spectrogram.MelStream``'s ``push``).
    """
    assert analysis.audio is not None
    sr = analysis.audio.sample_rate

    def blocks() -> Iterator[npt.NDArray[np.float32]]:
        for _, block in analysis.analysed_blocks():
            yield block
            if also is not None:
                also(block)

    env = smoothed_envelope_blocks(blocks(), sr, frame_length=params.frame_length,
                                   hop_length=params.hop_length, smoothing_s=params.smoothing_s)
    return segment_envelope(env, sr, analysis.audio.n_samples, params=params, label=label)


def analyze(data: BagData, settings: AnalysisSettings | None = None, *,
            with_mel: bool = False) -> Analysis:
    """Class label, optional denoise, and segmentation of a bag's audio.

    The audio is read in blocks (the envelope streamed: memory does not grow with the bag
    beyond its compact samples and, when denoising, the denoised signal). ``with_mel``: the
    mono mix's mel spectrogram too (:attr:`Analysis.mel`), in the envelope's pass when
    denoising is off.
    """
    settings = settings or AnalysisSettings()
    warnings: list[str] = []
    label = settings.label or class_from_filename(data.path)
    if label is None:
        label = UNKNOWN
        warnings.append(f"{data.path}: no class (leaf, twig, trunk, ambient) in the file name; "
                        "contact intervals are labelled 'unknown' (use --label)")
    embodiment = embodiment_from_filename(data.path)
    audio = data.audio
    if audio is None or audio.n_samples == 0:
        return Analysis(label, embodiment, audio, None, None, (), warnings)
    denoised = None
    mode = settings.denoise_mode
    sr = audio.sample_rate
    if mode != "off":
        from contact_viewer.signals.denoise import denoise, load_noise_reference

        noise = None
        if mode == "reference" and settings.noise_ref is not None:
            noise = load_noise_reference(settings.noise_ref, sr)
        denoised = denoise(audio.mono, sr, noise, mode=mode)
    analysis = Analysis(label, embodiment, audio, denoised, None, (), warnings, mode,
                        settings.noise_ref if mode == "reference" else None)
    columns: list[npt.NDArray[np.float32]] = []
    mel = None
    if with_mel and denoised is None:  # the mel of the mono mix, in the envelope's pass
        from contact_viewer.signals.spectrogram import MelStream

        mel = MelStream(sr)
    result = segment_signal(analysis, settings.params, label,
                            also=(lambda block: columns.append(mel.push(block)))
                            if mel is not None else None)
    if mel is not None:
        columns.append(mel.finish())
        analysis.mel = mel.spectrogram(columns)
    elif with_mel:
        analysis.mel_spectrogram()
    warnings += [f"{data.path}: {w}" for w in result.warnings]
    analysis.segmentation = result
    analysis.segments = Timebase.of(data).segments_to_s(result.segments)
    return analysis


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
        magnitude = force_magnitude(force_n)  # once: for the threshold and the runs
        threshold = force_threshold(magnitude) if given is None else given
        intervals = force_contact(t_s, force_n, threshold_n=threshold, magnitude_n=magnitude)
    lo, hi = float(t_s[0]), float(t_s[-1])
    if data.audio is not None and data.audio.n_samples:
        lo = max(lo, tb.audio_offset_s)
        hi = min(hi, tb.sample_to_s(data.audio.n_samples))  # just after the last sample
    hi = max(hi, lo)
    dis = disagreement(segments, intervals, span=(lo, hi),
                       min_duration_s=settings.min_disagreement_s)
    return ForceCheck(float(threshold), intervals, dis, wrench.topic)

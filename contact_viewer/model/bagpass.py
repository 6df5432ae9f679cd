"""The model pass over one bag: windows, ground truth, camera frames and predictions.

From a bag session (``session.BagSession``, opened by the command) to what the viewer,
``contact-viewer train``, ``embed`` and ``evaluate`` need (:func:`prepare_session`,
:func:`predict_session`): fixed windows over its audio with their ground truth (the label file's
intervals when the bag has one, else the automatic segmentation), the camera frame nearest
each window's centre (only for models that use images), the noise reference of the bag's
embodiment, and the model's per-window probabilities through the on-disk cache.

Windows, their truth and their camera frames are the bag session's window plan
(``session.BagSession.window_plan``): seconds from the first audio sample, converted to
seconds from the bag's first message (label files, exports) and to bag nanoseconds (frames,
Rerun) by the session's ``Timebase`` only.

Every window on the stride grid is predicted; its truth follows the window rule
(``window_rule``, ``--window-rule``: ``majority`` or ``inside``, counted per
class, see ``contact_viewer.segments.windows``), else None (unlabeled, left out of
training and metrics). The window plan places and labels the windows of ``dataset``,
``train`` and ``evaluate`` alike. Windows that would run past the end of
the audio are skipped, never padded, so the last ``< window_s`` seconds of a bag are not
classified.

The cache key of a bag's predictions is the bag's fingerprint, the audio topic, clock and
fallback audio format (they change the samples), the window grid (length, stride and every
window's times), the noise reference (whether denoising is on, and the reference's samples)
and the model's id: re-opening a bag or changing the segmentation thresholds hits it, and
no encoder runs again.

Nothing here imports torch: a ``features`` model predicts with numpy; a ``fusion`` model
loads its encoders on first use.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import BagError, ParameterError
from contact_viewer.segments.classes import AMBIENT, class_from_filename
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import (
    DEFAULT_WINDOW_RULE,
    Window,
    WindowRule,
)
from contact_viewer.session.analysis import embodiment_from_filename
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.timebase import Timebase
from contact_viewer.session.windows import (
    DEFAULT_MAX_FRAME_GAP_S,
    PlanFrames,
    TruthSource,
    WindowPlan,
)
from contact_viewer.streams.types import BagData, MonoSamples

if TYPE_CHECKING:
    from contact_viewer.bag.fingerprint import Fingerprint
    from contact_viewer.labels.reading import Reading
    from contact_viewer.model.base import Model
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.metrics import ClassificationMetrics
    from contact_viewer.model.predict import Predictions
    from contact_viewer.model.train import BagExamples
    from contact_viewer.session.label_file import CheckedLabels


# -- one bag, prepared ------------------------------------------------------------------------


@dataclass
class BagInput:
    """A bag ready for a model: audio, windows with truth, noise reference, frame source.

    Attributes:
        session: the bag's session (its reading, label file, analysis, timebase).
        plan: its window plan (windows, truth, nearest frames).
        samples: the audio's mono mix, read on demand (:attr:`audio` makes it one array).
        sr: its sample rate, Hz.
        noise_ref: the embodiment's noise reference at ``sr``, or None.
        noise_ref_path: its file, or None.
        frame_at: the lazy frame source (models that use images and bags with a camera).
        cache_key: identity of the audio and frames the model sees.
        warnings: what reading, the label file and the analysis noticed.
    """

    session: BagSession
    plan: WindowPlan
    samples: MonoSamples
    sr: int
    noise_ref: npt.NDArray[np.float32] | None
    noise_ref_path: Path | None
    frame_at: PlanFrames | None
    cache_key: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    @property
    def audio(self) -> npt.NDArray[np.float32]:
        """The mono mix, shape (n,), float32: a new array each call (4 bytes a sample)."""
        return self.samples.audio.mono

    @property
    def bag(self) -> Path:
        return self.session.path

    @property
    def data(self) -> BagData:
        """What reading the bag gave (no frames)."""
        return self.session.data

    @property
    def fingerprint(self) -> Fingerprint:
        return self.session.fingerprint

    @property
    def windows(self) -> list[Window]:
        """The windows, seconds from the first audio sample, truth by the rule."""
        return self.plan.windows

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The ground-truth intervals, seconds from the bag's first message."""
        return self.plan.segments

    @property
    def truth_source(self) -> TruthSource:
        return self.plan.truth_source

    @property
    def labels(self) -> CheckedLabels | None:
        """The label file as checked against this reading, when it gave the truth."""
        return self.session.labels if self.truth_source == "label_file" else None

    @property
    def label_file(self) -> Path | None:
        """The label file that gave the truth, or None."""
        return self.session.label_file if self.truth_source == "label_file" else None

    @property
    def label(self) -> str | None:
        """The bag's class (file name or ``--label``), or None."""
        return self.session.settings.analysis.label or class_from_filename(self.bag)

    @property
    def embodiment(self) -> str:
        return embodiment_from_filename(self.bag)

    @property
    def timebase(self) -> Timebase:
        return self.session.timebase

    @property
    def t0_ns(self) -> int:
        """Bag time of the first audio sample, ns."""
        return self.session.timebase.audio_start_ns

    @property
    def offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample."""
        return self.session.timebase.audio_offset_s


def prepare_session(session: BagSession, *, window_s: float, stride_s: float,
                    window_rule: WindowRule = DEFAULT_WINDOW_RULE,
                    max_frame_gap_s: float = DEFAULT_MAX_FRAME_GAP_S,
                    needs_images: bool = False) -> BagInput:
    """Plan a session's windows with their truth (``BagSession.segments``: intervals given
    to it, else its label file's, else the automatic segmentation) for a model.

    Args:
        session: the bag, read.
        window_s, stride_s: the window grid, seconds.
        window_rule: which windows get a truth.
        max_frame_gap_s: a window whose nearest frame is farther than this from its centre
            gets no image, seconds.
        needs_images: give a frame source (the model uses camera frames).

    Raises:
        BagError: the bag has no audio.
        LabelFileError: the label file is corrupt, foreign or newer.
        ConfigError: the noise reference cannot be read.
    """
    data = session.data
    if data.audio is None or data.audio.n_samples == 0:
        raise BagError("bag has no audio samples: there is nothing for the model to classify",
                       path=session.path)
    plan = session.window_plan(window_s, stride_s, window_rule, max_frame_gap_s=max_frame_gap_s)
    sr = data.audio.sample_rate
    ref_path = session.settings.analysis.noise_ref
    noise = None
    if ref_path is not None:
        from contact_viewer.signals.denoise import load_noise_reference

        noise = load_noise_reference(ref_path, sr)  # resampled to the bag's rate
    frame_at = plan.frame_source() if needs_images and data.image_times_ns.size else None
    read = session.settings.read
    key: dict[str, Any] = {
        "bag": session.fingerprint.to_dict(), "audio_topic": data.audio.topic,
        "mix": "mono_mean", "clock": read.clock,
        "fallback_format": [read.audio_rate, read.audio_channels, read.audio_format],
        "window_s": window_s, "stride_s": stride_s, "denoise": noise is not None,
        "image_topic": data.image_topic if needs_images else None,
        "max_frame_gap_s": max_frame_gap_s if needs_images else None,
    }
    return BagInput(session=session, plan=plan, samples=MonoSamples(data.audio), sr=sr, noise_ref=noise,
                    noise_ref_path=ref_path, frame_at=frame_at, cache_key=key,
                    warnings=session.warnings)


# -- predictions ------------------------------------------------------------------------------


@dataclass
class BagPredictions:
    """A model's predictions over one bag, with the truth of every window.

    Attributes:
        bag: the bag.
        windows: the windows, seconds from the first audio sample.
        truth: ground-truth class per window, or None (unlabeled).
        predictions: probabilities, argmax and confidence per window.
        timebase: the bag's timebase (window times -> bag ns, seconds from its start).
        truth_source: where the truth came from (``label_file``, ``segmentation``,
            ``given``).
        label_file: the label file used, or None.
        noise_ref: the noise reference used, or None.
        frames_read: whether camera frames were read (False on a cache hit or for an
            audio-only model).
        seconds: wall time of the prediction stage (embedding, head, cache), s.
        warnings: what was noticed.
        window_rule: the rule that gave ``truth``.
        fingerprint: the bag's fingerprint, or None when not known.
        segments: the truth intervals, seconds from the bag's first message.
        reading: how the audio was read (decoded duration, first sample), or None.
        labels: the label file as checked against that reading, or None.
    """

    bag: Path
    windows: list[Window]
    truth: list[str | None]
    predictions: Predictions
    timebase: Timebase
    truth_source: TruthSource
    label_file: Path | None = None
    noise_ref: Path | None = None
    frames_read: bool = False
    seconds: float = 0.0
    warnings: list[str] = field(default_factory=list)
    window_rule: WindowRule = DEFAULT_WINDOW_RULE
    fingerprint: Fingerprint | None = None
    segments: tuple[Segment, ...] = ()
    reading: Reading | None = None
    labels: CheckedLabels | None = None

    def __len__(self) -> int:
        return len(self.windows)

    @property
    def classes(self) -> tuple[str, ...]:
        return self.predictions.classes

    @property
    def t0_ns(self) -> int:
        """Bag time of the first audio sample, ns."""
        return self.timebase.audio_start_ns

    @property
    def start_ns(self) -> int:
        """Bag time of the bag's first message, ns."""
        return self.timebase.start_ns

    @property
    def offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample."""
        return self.timebase.audio_offset_s

    @property
    def from_cache(self) -> bool:
        return self.predictions.from_cache

    @property
    def predicted(self) -> list[str]:
        """Predicted class per window."""
        return self.predictions.labels

    def centres_ns(self) -> npt.NDArray[np.int64]:
        """Window centres on the bag's clock, int64 ns."""
        return self.timebase.audio_s_to_ns(np.array([w.center_s for w in self.windows],
                                                    dtype=np.float64))

    def span_s(self, i: int) -> tuple[float, float]:
        """Window ``i``'s start and end, seconds from the bag's first message."""
        w = self.windows[i]
        return self.timebase.audio_s_to_s(w.start_s), self.timebase.audio_s_to_s(w.end_s)

    def errors(self) -> npt.NDArray[np.bool_]:
        """Per window: labelled and predicted wrong."""
        pred = self.predicted
        return np.array([t is not None and t != p for t, p in zip(self.truth, pred, strict=True)],
                        dtype=bool)

    def metrics(self) -> ClassificationMetrics:
        """Metrics of this bag's labelled windows."""
        from contact_viewer.model.metrics import classification_metrics

        return classification_metrics(self.truth, self.predicted, self.classes, ambient=AMBIENT)


def predict_session(session: BagSession, model: Model, *, cache: ModelCache | None = None,
                    stride_s: float | None = None,
                    window_rule: WindowRule = DEFAULT_WINDOW_RULE,
                    max_frame_gap_s: float = DEFAULT_MAX_FRAME_GAP_S) -> BagPredictions:
    """Predict every window of a session's bag, pair the predictions with the truth
    (``BagSession.segments``) and attach them to the session (``session.predictions``).

    Windows are the model's ``window_s`` long, every ``stride_s`` (None: the model's
    stride). The bag is not read again; camera frames are read (one more pass) only for a
    model that uses images and only when its predictions are not cached.

    Raises:
        ModelError: the model needs camera frames and the bag has none (or none near a
            window), or the windows do not fit the model.
        BagError, LabelFileError, ConfigError: the bag has no audio, its label file or the
            noise reference cannot be used.
    """
    from contact_viewer.model.predict import predict_windows

    stride = stride_s if stride_s is not None else model.config.stride_s
    if not (math.isfinite(stride) and stride > 0):
        raise ParameterError(f"stride_s={stride!r} must be > 0 seconds")
    prepared = prepare_session(session, window_s=model.config.window_s, stride_s=stride,
                               window_rule=window_rule, max_frame_gap_s=max_frame_gap_s,
                               needs_images=model.requires_images)
    started = time.perf_counter()
    predictions = predict_windows(model, prepared.samples, prepared.sr, prepared.windows,
                                  frame_at=prepared.frame_at, noise_ref=prepared.noise_ref,
                                  cache_key=prepared.cache_key if cache is not None else None,
                                  cache=cache)
    seconds = time.perf_counter() - started
    frames_read = prepared.frame_at is not None and prepared.frame_at.loaded
    result = BagPredictions(
        bag=prepared.bag, windows=prepared.windows, truth=prepared.plan.truth,
        predictions=predictions, timebase=session.timebase,
        truth_source=prepared.truth_source, label_file=prepared.label_file,
        noise_ref=prepared.noise_ref_path, frames_read=frames_read, seconds=seconds,
        warnings=prepared.warnings, window_rule=window_rule,
        fingerprint=prepared.fingerprint, segments=prepared.segments,
        reading=session.reading, labels=prepared.labels)
    session.predictions = result
    return result


def training_examples(prepared: BagInput, bag_id: str, group: str | None = None
                      ) -> BagExamples:
    """The :class:`~contact_viewer.model.BagExamples` of a prepared bag (for ``train_model``).

    ``group`` is what stays on one side of the validation split with it (None: the
    specimen of ``bag_id``).
    """
    from contact_viewer.model.train import BagExamples

    return BagExamples(bag_id, prepared.audio, float(prepared.sr), prepared.windows,
                       prepared.frame_at, prepared.noise_ref, group)

"""The model pass over one bag: windows, ground truth, camera frames and predictions.

From a bag on disk to what the viewer, ``contact-viewer train`` and ``contact-viewer
evaluate`` need: fixed windows over its audio with their ground truth (the label file's
intervals when the bag has one, else the automatic segmentation), the camera frame nearest
each window's centre (only for models that use images), the noise reference of the bag's
embodiment, and the model's per-window probabilities through the on-disk cache.

Time bases (all on the bag's clock chosen by ``ReadOptions.clock``):

- windows (:class:`~contact_viewer.segments.windows.Window`): seconds from the first audio
  sample, the time base of the model's input;
- intervals (label files, ``Analysis.segments``) and the ``t_start_s`` / ``t_end_s`` of
  exports: seconds from the bag's first message; :attr:`BagPredictions.offset_s` converts;
- camera frames and Rerun timestamps: integer nanoseconds; a window's centre is at
  ``t0_ns + center_s * 1e9`` with ``t0_ns`` the first audio sample's time.

Every window on the stride grid is predicted; its truth follows the window rule
(``PassSettings.window_rule``, ``--window-rule``: ``majority`` or ``inside``, counted per
class, see ``contact_viewer.segments.windows``), else None (unlabeled, left out of
training and metrics). :func:`bag_windows` is the one function that places and labels
windows for ``dataset``, ``train`` and ``evaluate``. Windows that would run past the end of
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
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import BagError, ParameterError
from contact_viewer.segments.classes import AMBIENT, CLASSES, class_from_filename
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import (
    DEFAULT_WINDOW_RULE,
    WINDOW_RULES,
    Window,
    WindowRule,
    plan_windows,
)
from contact_viewer.session.analysis import Analysis, AnalysisSettings, analyze, embodiment_from_filename
from contact_viewer.streams.frames import frame_rgb
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.types import BagData, ImageFrame
from contact_viewer.units import NS_PER_S

if TYPE_CHECKING:
    from contact_viewer.bag.fingerprint import Fingerprint
    from contact_viewer.bag.roles import StreamRoles
    from contact_viewer.labels.schema import Reading
    from contact_viewer.model.base import Model
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.metrics import ClassificationMetrics
    from contact_viewer.model.predict import Predictions
    from contact_viewer.model.train import BagExamples
    from contact_viewer.session.label_file import CheckedLabels

#: A window with no camera frame closer than this to its centre has no image, seconds.
DEFAULT_MAX_FRAME_GAP_S = 0.5

TruthSource = Literal["label_file", "segmentation", "given"]


@dataclass(frozen=True)
class PassSettings:
    """How a bag is read and labelled for the model pass.

    Attributes:
        read: topics, fallback audio format, clock.
        analysis: segmentation parameters and class (used when the bag has no label file),
            and the noise reference (``noise_ref``; None = no denoising). The reference is
            given to the model, which uses it as the noise floor (``features``) or denoises
            with it (``fusion`` with ``fusion.denoise``).
        stride_s: hop between windows, seconds; None = the model's ``stride_s``.
        max_frame_gap_s: a window whose nearest camera frame is farther than this from its
            centre gets no image, seconds.
        window_rule: which windows get a truth, ``majority`` or ``inside`` (see
            ``contact_viewer.segments.windows``).
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    stride_s: float | None = None
    max_frame_gap_s: float = DEFAULT_MAX_FRAME_GAP_S
    window_rule: WindowRule = DEFAULT_WINDOW_RULE

    def __post_init__(self) -> None:
        if self.window_rule not in WINDOW_RULES:
            raise ParameterError(f"window rule {self.window_rule!r} is unknown; known: "
                                 f"{', '.join(WINDOW_RULES)}")


# -- windows and truth ------------------------------------------------------------------------


def bag_windows(data: BagData, segments: Sequence[Segment], *, window_s: float,
                stride_s: float, rule: WindowRule = DEFAULT_WINDOW_RULE,
                classes: Sequence[str] | None = CLASSES) -> list[Window]:
    """Windows over a bag's audio, labelled by ``rule``: the one function ``dataset``,
    ``train`` and ``evaluate`` place and label windows with.

    Args:
        data: the bag as read (its audio and the time of its first sample).
        segments: ground-truth intervals, seconds from the bag's **first message** (label
            files, ``Analysis.segments``); shifted here to the audio's time base.
        window_s: window length, seconds (> 0).
        stride_s: hop between window starts, seconds (> 0).
        rule: ``majority`` or ``inside`` (``contact_viewer.segments.windows``).
        classes: labels accepted as truth (others, e.g. ``unknown``, label nothing).

    Returns:
        Every grid window in order, seconds from the first audio sample, truth None where
        the rule gives none; windows that would run past the last sample are skipped (no
        padding). Empty without audio.
    """
    audio = data.audio
    if audio is None or audio.n_samples == 0:
        return []
    offset = data.audio_offset_s
    return plan_windows(audio.duration_s, [s.shifted(-offset) for s in segments],
                        window_s=window_s, stride_s=stride_s, rule=rule, classes=classes)


# -- camera frames ------------------------------------------------------------------------------


@dataclass
class NearestFrames:
    """The camera frame nearest each requested time (see :func:`frames_for`).

    Attributes:
        times_ns: the requested times, bag clock, shape (n,).
        frame_times_ns: time of the frame picked for each, shape (n,); -1 where none is
            within the gap (or the bag has no camera).
        topic: the camera topic the frames came from, or None.
        frames: the kept frames by time (only those picked: one per distinct frame).
    """

    times_ns: npt.NDArray[np.int64]
    frame_times_ns: npt.NDArray[np.int64]
    topic: str | None
    frames: dict[int, ImageFrame]
    _rgb: dict[int, npt.NDArray[np.uint8]] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.times_ns)

    def rgb(self, i: int) -> npt.NDArray[np.uint8] | None:
        """The frame picked for request ``i`` as (H, W, 3) uint8 RGB, or None (decoded once)."""
        t = int(self.frame_times_ns[i])
        if t < 0:
            return None
        if t not in self._rgb:
            self._rgb[t] = frame_rgb(self.frames[t])
        return self._rgb[t]


def frames_for(bag: Path, times_ns: npt.ArrayLike, *, read: ReadOptions | None = None,
               topic: str | None = None, max_gap_s: float | None = DEFAULT_MAX_FRAME_GAP_S,
               ) -> NearestFrames:
    """Read only the camera frames nearest to the given times, in one pass over the bag.

    Frames are streamed through a sink that keeps a frame only while it is the nearest one
    so far to some requested time, so at most one frame per request is ever held. "Nearest"
    is on the clock ``read.clock`` selects, the same clock the audio's ``t0_ns`` uses, so
    pass window centres as ``t0_ns + center_s * 1e9``. Ties go to the earlier frame.

    Args:
        bag: the bag.
        times_ns: requested times, int64 nanoseconds on the bag's clock, any order.
        read: how to read the bag (topics, clock).
        topic: camera topic; None = the bag's primary camera.
        max_gap_s: a frame farther than this from a request is not taken, seconds; None =
            no limit.

    Raises:
        BagError, StreamError: the bag cannot be read.
    """
    from contact_viewer.streams.read import read_bag

    targets = np.asarray(times_ns, dtype=np.int64).reshape(-1)
    n = targets.size
    big = np.iinfo(np.int64).max
    best_dt = np.full(n, big, dtype=np.int64)
    best_t = np.full(n, -1, dtype=np.int64)
    gap_ns = big if max_gap_s is None else round(max_gap_s * NS_PER_S)
    kept: dict[int, ImageFrame] = {}
    users: dict[int, int] = {}  # frame time -> how many requests it is the nearest of
    chosen: list[str | None] = [topic]

    def on_roles(roles: StreamRoles) -> None:
        if chosen[0] is None:
            chosen[0] = roles.image

    def sink(frame: ImageFrame) -> None:
        if frame.topic != chosen[0] or n == 0:
            return
        d = np.abs(targets - frame.t_ns)
        better = (d < best_dt) | ((d == best_dt) & (frame.t_ns < best_t))
        better &= d <= gap_ns
        if not better.any():
            return
        old, counts = np.unique(best_t[better], return_counts=True)
        for t, c in zip(old.tolist(), counts.tolist(), strict=True):
            if t >= 0:
                users[t] -= c
                if users[t] == 0:
                    del users[t], kept[t]
        best_dt[better] = d[better]
        best_t[better] = frame.t_ns
        users[frame.t_ns] = users.get(frame.t_ns, 0) + int(better.sum())
        kept[frame.t_ns] = frame

    read_bag(Path(bag), read, frame_sink=sink, roles_sink=on_roles)
    return NearestFrames(times_ns=targets, frame_times_ns=best_t, topic=chosen[0], frames=kept)


class WindowFrames:
    """A ``frame_at(t_s)`` for :func:`~contact_viewer.model.predict_windows`, read lazily.

    The frames nearest every window's centre are read in one pass (:func:`frames_for`) on
    the first call, so a cache hit never reads a frame.

    Args:
        bag: the bag.
        read: how it is read (the clock).
        t0_ns: bag time of the first audio sample.
        centres_s: window centres, seconds from the first audio sample.
        max_gap_s: see :func:`frames_for`.
    """

    def __init__(self, bag: Path, read: ReadOptions, t0_ns: int, centres_s: Sequence[float],
                 max_gap_s: float | None = DEFAULT_MAX_FRAME_GAP_S) -> None:
        self.bag = bag
        self.read = read
        self.t0_ns = t0_ns
        self.centres_ns = np.array([t0_ns + round(c * NS_PER_S) for c in centres_s], dtype=np.int64)
        self.max_gap_s = max_gap_s
        self.frames: NearestFrames | None = None
        self._index = {int(t): i for i, t in enumerate(self.centres_ns)}

    @property
    def loaded(self) -> bool:
        """Whether the frame pass has run."""
        return self.frames is not None

    def __call__(self, t_s: float) -> npt.NDArray[np.uint8] | None:
        """The frame nearest ``t_s`` seconds after the first audio sample, or None."""
        if self.frames is None:
            self.frames = frames_for(self.bag, self.centres_ns, read=self.read,
                                     max_gap_s=self.max_gap_s)
        t_ns = self.t0_ns + round(t_s * NS_PER_S)
        i = self._index.get(t_ns)
        if i is None:  # not a window centre: the nearest requested one
            if not len(self.centres_ns):
                return None
            i = int(np.argmin(np.abs(self.centres_ns - t_ns)))
        return self.frames.rgb(i)


# -- one bag, prepared ------------------------------------------------------------------------


@dataclass
class BagInput:
    """A bag ready for a model: audio, windows with truth, noise reference, frame source.

    Attributes:
        bag: the bag.
        data: what reading it gave (no frames).
        fingerprint: its identity.
        windows: the windows (seconds from the first audio sample), truth by the rule.
        segments: the ground-truth intervals, seconds from the bag's first message.
        truth_source: ``label_file``, ``segmentation`` or ``given`` (by the caller).
        label_file: the label file used, or None.
        audio: mono mix, shape (n,), float32.
        sr: its sample rate, Hz.
        noise_ref: the embodiment's noise reference at ``sr``, or None.
        noise_ref_path: its file, or None.
        frame_at: the lazy frame source (models that use images and bags with a camera).
        cache_key: identity of the audio and frames the model sees.
        label: the bag's class (file name or ``--label``), or None.
        embodiment: ``probe`` or ``robot`` (file name).
        warnings: what was noticed.
        labels: the label file as checked against this reading (``check_labels``), or None.
    """

    bag: Path
    data: BagData
    fingerprint: Fingerprint
    windows: list[Window]
    segments: tuple[Segment, ...]
    truth_source: TruthSource
    label_file: Path | None
    audio: npt.NDArray[np.float32]
    sr: int
    noise_ref: npt.NDArray[np.float32] | None
    noise_ref_path: Path | None
    frame_at: WindowFrames | None
    cache_key: dict[str, Any]
    label: str | None
    embodiment: str
    warnings: list[str] = field(default_factory=list)
    labels: CheckedLabels | None = None

    @property
    def t0_ns(self) -> int:
        """Bag time of the first audio sample, ns."""
        assert self.data.audio is not None
        return self.data.audio.t0_ns

    @property
    def offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample."""
        return self.data.audio_offset_s


def prepare_bag(
    bag: Path,
    *,
    window_s: float,
    stride_s: float,
    settings: PassSettings | None = None,
    labels_dir: Path | None = None,
    needs_images: bool = False,
    data: BagData | None = None,
    analysis: Analysis | None = None,
    truth: Sequence[Segment] | None = None,
) -> BagInput:
    """Read a bag (unless ``data`` is given) and plan its windows with their truth.

    Truth: ``truth`` when given; else the label file's intervals when the bag has one (a
    corrupt or foreign label file is an error, never silently replaced); else the
    automatic segmentation (``analysis``, computed when not given), labelled with the class
    from the file name or ``settings.analysis.label``.

    Args:
        bag: the bag.
        window_s, stride_s: the window grid, seconds.
        settings: reading, segmentation and noise reference.
        labels_dir: folder of label files (see ``session.label_file.find_label_file``).
        needs_images: give a frame source (the model uses camera frames).
        data: the bag as already read with ``settings.read`` (the viewer has), or None.
        analysis: its analysis with ``settings.analysis``, or None.
        truth: intervals to use as truth, seconds from the bag's first message, or None.

    Raises:
        BagError: the bag has no audio.
        LabelFileError: the label file is corrupt, foreign or newer.
        ConfigError: the noise reference cannot be read.
    """
    from contact_viewer.bag.fingerprint import fingerprint as bag_fingerprint

    settings = settings or PassSettings()
    bag = Path(bag)
    if data is None:
        from contact_viewer.streams.read import read_bag

        data = read_bag(bag, settings.read)
    warnings = list(data.warnings)
    if data.audio is None or data.audio.n_samples == 0:
        raise BagError("bag has no audio samples: there is nothing for the model to classify",
                       path=bag)
    fp = bag_fingerprint(bag)
    label_file: Path | None = None
    checked: CheckedLabels | None = None
    source: TruthSource
    if truth is not None:
        segments, source = tuple(truth), "given"
    else:
        from contact_viewer.session.label_file import check_labels, read_bag_labels

        path, doc = read_bag_labels(bag, fp, labels_dir)
        if doc is not None:
            # Checked against this reading: recomputed when made from another one.
            checked = check_labels(path, doc, data, settings.analysis, analysis=analysis)
            warnings += checked.warnings
            segments, source, label_file = checked.segments, "label_file", path
        else:
            if analysis is None:
                analysis = analyze(data, settings.analysis)
                warnings += analysis.warnings
            segments, source = analysis.segments, "segmentation"
    windows = bag_windows(data, segments, window_s=window_s, stride_s=stride_s,
                          rule=settings.window_rule)

    sr = data.audio.sample_rate
    ref_path = settings.analysis.noise_ref
    noise = None
    if ref_path is not None:
        from contact_viewer.signals.denoise import load_noise_reference

        noise = load_noise_reference(ref_path, sr)  # resampled to the bag's rate
    frame_at = None
    if needs_images and data.image_times_ns.size:
        frame_at = WindowFrames(bag, settings.read, data.audio.t0_ns,
                                [w.center_s for w in windows], settings.max_frame_gap_s)
    read = settings.read
    key: dict[str, Any] = {
        "bag": fp.to_dict(), "audio_topic": data.audio.topic, "mix": "mono_mean",
        "clock": read.clock, "fallback_format": [read.audio_rate, read.audio_channels,
                                                 read.audio_format],
        "window_s": window_s, "stride_s": stride_s, "denoise": noise is not None,
        "image_topic": data.image_topic if needs_images else None,
        "max_frame_gap_s": settings.max_frame_gap_s if needs_images else None,
    }
    label = settings.analysis.label or class_from_filename(bag)
    return BagInput(bag=bag, data=data, fingerprint=fp, windows=windows, segments=segments,
                    truth_source=source, label_file=label_file, audio=data.audio.mono, sr=sr,
                    noise_ref=noise, noise_ref_path=ref_path, frame_at=frame_at, cache_key=key,
                    label=label, embodiment=embodiment_from_filename(bag), warnings=warnings,
                    labels=checked if source == "label_file" else None)


# -- predictions ------------------------------------------------------------------------------


@dataclass
class BagPredictions:
    """A model's predictions over one bag, with the truth of every window.

    Attributes:
        bag: the bag.
        windows: the windows, seconds from the first audio sample.
        truth: ground-truth class per window, or None (unlabeled).
        predictions: probabilities, argmax and confidence per window.
        t0_ns: bag time of the first audio sample, ns.
        start_ns: bag time of the bag's first message, ns.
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
    t0_ns: int
    start_ns: int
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
    def offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample."""
        return (self.t0_ns - self.start_ns) / NS_PER_S

    @property
    def from_cache(self) -> bool:
        return self.predictions.from_cache

    @property
    def predicted(self) -> list[str]:
        """Predicted class per window."""
        return self.predictions.labels

    def centres_ns(self) -> npt.NDArray[np.int64]:
        """Window centres on the bag's clock, int64 ns."""
        return np.array([self.t0_ns + round(w.center_s * NS_PER_S) for w in self.windows],
                        dtype=np.int64)

    def errors(self) -> npt.NDArray[np.bool_]:
        """Per window: labelled and predicted wrong."""
        pred = self.predicted
        return np.array([t is not None and t != p for t, p in zip(self.truth, pred, strict=True)],
                        dtype=bool)

    def metrics(self) -> ClassificationMetrics:
        """Metrics of this bag's labelled windows."""
        from contact_viewer.model.metrics import classification_metrics

        return classification_metrics(self.truth, self.predicted, self.classes, ambient=AMBIENT)


def predict_bag(
    bag: Path,
    model: Model,
    *,
    settings: PassSettings | None = None,
    labels_dir: Path | None = None,
    cache: ModelCache | None = None,
    data: BagData | None = None,
    analysis: Analysis | None = None,
    truth: Sequence[Segment] | None = None,
) -> BagPredictions:
    """Predict every window of a bag and pair the predictions with the truth.

    Windows are the model's ``window_s`` long, every ``settings.stride_s`` (default: the
    model's stride). See :func:`prepare_bag` for where the truth comes from.

    Args:
        bag: the bag.
        model: from :func:`~contact_viewer.model.load_model`.
        settings: reading, segmentation, noise reference, stride.
        labels_dir: folder of label files.
        cache: where predictions (and fusion embeddings) are cached; None = no cache.
        data, analysis: the bag as already read / analysed with ``settings`` (the viewer
            passes its own, so the bag is read once).
        truth: intervals to take as truth (seconds from the bag's first message).

    Raises:
        ModelError: the model needs camera frames and the bag has none (or none near a
            window), or the windows do not fit the model.
        BagError, StreamError, LabelFileError, ConfigError: the bag, its label file or the
            noise reference cannot be used.
    """
    from contact_viewer.model.predict import predict_windows
    from contact_viewer.session.label_file import reading_of

    settings = settings or PassSettings()
    stride = settings.stride_s if settings.stride_s is not None else model.config.stride_s
    if not (math.isfinite(stride) and stride > 0):
        raise ParameterError(f"stride_s={stride!r} must be > 0 seconds")
    prepared = prepare_bag(bag, window_s=model.config.window_s, stride_s=stride,
                           settings=settings, labels_dir=labels_dir,
                           needs_images=model.requires_images, data=data, analysis=analysis,
                           truth=truth)
    started = time.perf_counter()
    predictions = predict_windows(model, prepared.audio, prepared.sr, prepared.windows,
                                  frame_at=prepared.frame_at, noise_ref=prepared.noise_ref,
                                  cache_key=prepared.cache_key if cache is not None else None,
                                  cache=cache)
    seconds = time.perf_counter() - started
    frames_read = prepared.frame_at is not None and prepared.frame_at.loaded
    return BagPredictions(
        bag=prepared.bag, windows=prepared.windows, truth=[w.truth for w in prepared.windows],
        predictions=predictions, t0_ns=prepared.t0_ns, start_ns=prepared.data.start_ns,
        truth_source=prepared.truth_source, label_file=prepared.label_file,
        noise_ref=prepared.noise_ref_path, frames_read=frames_read, seconds=seconds,
        warnings=prepared.warnings, window_rule=settings.window_rule,
        fingerprint=prepared.fingerprint, segments=prepared.segments,
        reading=reading_of(prepared.data, settings.analysis), labels=prepared.labels)


def training_examples(prepared: BagInput, bag_id: str, group: str | None = None
                      ) -> BagExamples:
    """The :class:`~contact_viewer.model.BagExamples` of a prepared bag (for ``train_model``).

    ``group`` is what stays on one side of the validation split with it (None: the
    specimen of ``bag_id``).
    """
    from contact_viewer.model.train import BagExamples

    return BagExamples(bag_id, prepared.audio, float(prepared.sr), prepared.windows,
                       prepared.frame_at, prepared.noise_ref, group)

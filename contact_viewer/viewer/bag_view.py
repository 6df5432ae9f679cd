"""The main job: one bag session into one Rerun recording, streamed while the bag is read.

:func:`open_logged` reads a bag into a :class:`~contact_viewer.session.BagSession` while its
camera frames and audio go into the recording (a long bag shows its first seconds early);
:func:`log_session` logs what the session derives: envelope, thresholds, intervals,
spectrograms, force and the info panel. :func:`log_bag` is the two together. A model's
predictions are not this module's: the command adds them (``viewer.predictions``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt
import rerun as rr

from blueprints import paths
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import Analysis, ForceCheck
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.types import BagData, EncodedFrames, ImageFrame, mix_to_mono
from contact_viewer.viewer import log
from contact_viewer.viewer.flushing import release_freed
from contact_viewer.viewer.frame_budget import FrameBudget
from contact_viewer.viewer.frames import FrameLogger
from contact_viewer.viewer.info import info_markdown
from contact_viewer.viewer.mel import MelBackground, MelFirstPass, log_mel, log_mel_stream
from contact_viewer.viewer.waveform import WaveformLogger, log_waveform

if TYPE_CHECKING:
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.session.label_file import CheckedLabels, StoredLabels


@dataclass
class BagView:
    """What was logged: a bag's session, the number of camera frames logged, and a model's
    predictions when the command added them (``viewer.predictions.log_model_pass``).

    The session's warnings (``session.warnings``) are the caller's to print.
    """

    session: BagSession
    frames_logged: int = 0
    predictions: BagPredictions | None = None

    @property
    def data(self) -> BagData:
        return self.session.data

    @property
    def analysis(self) -> Analysis:
        return self.session.analysis

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The intervals shown, seconds from the bag's first message."""
        return self.session.segments

    @property
    def labels(self) -> CheckedLabels | None:
        """The label file as checked against this reading, or None (automatic intervals)."""
        return self.session.labels

    @property
    def force(self) -> ForceCheck | None:
        return self.session.force


#: What :func:`log_session` can leave out (``omit``): the mel window at the cursor (five
#: 2-s images a second) and the force panels' series (the aligned strip's |F| is always
#: logged). A headless viewer sent a 30-min take without its frames held 1182 MB, 945 MB
#: without the mel window.
OMITTABLE = frozenset({paths.MEL_LIVE, paths.FORCE_ROOT})


class Opened(NamedTuple):
    """What :func:`open_logged` gives: the session, the camera frames logged, and the mel
    spectrogram's first pass made while the bag was read (for :func:`log_session`), or None."""

    session: BagSession
    frames: int
    mel_pass: MelFirstPass | None = None


def open_logged(path: Path, rec: rr.RecordingStream, settings: SessionSettings | None = None,
                *, raw_images: bool = False,
                on_roles: Callable[[StreamRoles], None] | None = None,
                labels: StoredLabels | None = None, saves_labels: bool = False,
                frames: bool = True) -> Opened:
    """Read ``path`` into a session, logging camera frames and audio into ``rec`` as they
    are read, and making the mel spectrogram's first pass on a thread of its own
    (``viewer.mel.MelBackground``); returns (session, frames logged, that pass).
    ``frames`` False: the frames are not read (their times are); :class:`FramePass` logs
    them after.

    Args:
        path: the bag.
        rec: the recording.
        settings: reading, analysis, label files.
        raw_images: log raw frames uncompressed instead of JPEG.
        on_roles: told the chosen topics before the pass (the command sends its layout then).
        labels: the bag's label file, already loaded by the caller (``tune``), or None (the
            session finds it under its ``label_policy``).
        saves_labels: the caller writes the checked label document back (``tune``; see
            ``BagSession.saves_labels``).
    """
    log.log_styles(rec)
    frame_logger = FrameLogger(rec, raw=raw_images)
    waveform = WaveformLogger(rec, paths.AUDIO_WAVEFORM)

    def bag_start(start_ns: int) -> None:
        frame_logger.start_ns = start_ns  # the zero of the ``bag_seconds`` timeline

    mel = MelBackground()

    def audio_block(first: int, block: npt.NDArray[np.float32], sample_rate: int,
                    t0_ns: int) -> None:
        # While the bag is read: the audio's clock (sample -> bag ns) and the bag's start.
        start = t0_ns if frame_logger.start_ns is None else frame_logger.start_ns
        mono = mix_to_mono(block)  # AudioStream.mono_block's values: log_session's mel reads them
        waveform.add(first, mono, Timebase(start, t0_ns, sample_rate))
        mel.push(first, mono, sample_rate)

    try:
        session = BagSession.open(path, settings, frame_sink=frame_logger if frames else None,
                                  audio_sink=audio_block, roles_sink=on_roles,
                                  start_sink=bag_start, labels=labels,
                                  saves_labels=saves_labels)
    finally:
        frame_logger.close()
        waveform.close()
        mel_pass = mel.result()
    release_freed()  # what reading let go of (the bag's index, the frames' buffers)
    return Opened(session, frame_logger.count, mel_pass)


class _Admitted:
    """:class:`FramePass`'s frame sink: the frames its budget admits (all without one), to
    its logger; a chunk's compressed frames at once (``streams.types.FrameColumnSink``)."""

    def __init__(self, logger: FrameLogger, budget: FrameBudget | None) -> None:
        self.logger, self.budget = logger, budget

    def __call__(self, frame: ImageFrame) -> None:
        if self.budget is None or self.budget.admits(frame):
            self.logger(frame)

    def add_encoded(self, frames: EncodedFrames) -> None:
        chosen = frames if self.budget is None else self.budget.admitted(frames)
        if len(chosen):
            self.logger.add_encoded(chosen)


class FramePass:
    """The camera frames of a session opened without them (``open_logged(frames=False)``),
    logged into ``rec`` by a pass of their own (``streams.read.read_frames``) on a thread,
    so a command can take its user's input meanwhile (``tune`` on a long take: the session
    opens once the audio and force are read, the frames follow).

    ``rec``: best a stream of its own for the same recording (same application and
    recording id, same viewer), so the session's flushes do not wait for frames.
    ``budget_bytes``: a live viewer's frames are thinned to that many bytes over the take
    (``viewer.frame_budget.FrameBudget``, :attr:`budget`); None logs every frame.
    """

    def __init__(self, session: BagSession, rec: rr.RecordingStream, *,
                 raw_images: bool = False, budget_bytes: int | None = None,
                 on_done: Callable[[FramePass], None] | None = None) -> None:
        self.session = session
        data = session.data
        self.budget = (FrameBudget(budget_bytes, data.start_ns, float(data.duration_s),
                                   topics=len(data.roles.cameras) if data.roles else 1,
                                   raw=raw_images)
                       if budget_bytes is not None else None)
        self.on_done = on_done  # told on the pass's thread once it ended (not when stopped)
        self.rec = rec
        self.count = 0
        self.warnings: list[str] = []
        self.error: BaseException | None = None
        self.finished_s: float | None = None  # seconds the pass took, once it ended
        self._stop = threading.Event()
        self._logger = FrameLogger(rec, raw=raw_images)
        self._logger.start_ns = session.data.start_ns
        self._thread = threading.Thread(target=self._run, name="cv-frames", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from contact_viewer.streams.read import read_frames

        started = time.perf_counter()
        roles = self.session.data.roles
        try:
            if roles is not None and roles.cameras:
                done = read_frames(self.session.path, roles, self.session.settings.read,
                                   _Admitted(self._logger, self.budget),
                                   should_stop=self._stop.is_set)
                self.warnings += done.warnings
        except Exception as err:  # told at close: the session goes on without frames
            self.error = err
        finally:
            try:
                self._logger.close()
            except Exception as err:
                self.error = self.error or err
            self.count = self._logger.count
            self.finished_s = time.perf_counter() - started
        if self.on_done is not None and not self._stop.is_set():
            self.on_done(self)

    def describe(self) -> str:
        """The frames logged, for the user: "all N logged", or how many of how many."""
        return (self.budget.describe() if self.budget is not None
                else f"all {self.count} logged")

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait for the pass to end; True when it has."""
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def stop(self) -> None:
        """End the pass at the next frame and wait for it."""
        self._stop.set()
        self._thread.join()


def log_session(session: BagSession, rec: rr.RecordingStream, *,
                frames_logged: int = 0, model: str | None = None,
                mel_pass: MelFirstPass | None = None,
                omit: frozenset[str] = frozenset()) -> BagView:
    """Log what ``session`` derives into ``rec``: the denoised waveform, E(t) and the
    thresholds, the mel spectrogram, the playable clip, the intervals (``session.segments``),
    force and its check, and the info panel (naming ``model``, the model whose predictions
    the command adds, when given). ``mel_pass``: :func:`open_logged`'s first pass of the
    spectrogram (computed here otherwise). ``omit``: of :data:`OMITTABLE`, the entities not
    to log (a live viewer whose layout shows them nowhere: ``TuneLayout.unshown``)."""
    data = session.data
    analysis = session.analysis  # first, so the label file's check reuses it
    segments = session.segments
    audio = data.audio
    tb = session.timebase
    if audio is not None and analysis.segmentation is not None:
        if analysis.denoised is not None:
            log_waveform(rec, analysis.denoised, tb, paths.AUDIO_DENOISED)
        log.log_envelope(rec, analysis.segmentation, tb)
        def mono() -> Iterator[npt.NDArray[np.float32]]:  # never the whole mix as float32
            return (block for _, block in audio.mono_blocks())

        live_mel = paths.MEL_LIVE not in omit
        if analysis.mel is not None:
            log_mel(rec, analysis.mel, tb, live=live_mel)
        else:  # streamed twice: the whole-bag spectrogram is never held
            log_mel_stream(rec, mono, audio.n_samples, audio.sample_rate, tb,
                           first_pass=mel_pass, live=live_mel)
        log.log_audio_clip(rec, mono, audio.n_samples, tb)
    log.log_segments(rec, segments, tb)
    check = None
    if data.wrench is not None:
        log.log_force(rec, data.wrench, tb, series=paths.FORCE_ROOT not in omit)
        check = session.force
    if check is not None:
        log.log_force_lanes(rec, check.intervals, check.disagreement, tb, analysis.label)
    log.log_info(rec, info_markdown(data, analysis, segments, check, model=model))
    return BagView(session=session, frames_logged=frames_logged)


def log_bag(path: Path, rec: rr.RecordingStream, settings: SessionSettings | None = None, *,
            raw_images: bool = False, on_roles: Callable[[StreamRoles], None] | None = None,
            labels: StoredLabels | None = None) -> BagView:
    """Read ``path`` and log every stream, the analysis and the info panel into ``rec``
    (:func:`open_logged` then :func:`log_session`)."""
    session, frames, mel_pass = open_logged(path, rec, settings, raw_images=raw_images,
                                            on_roles=on_roles, labels=labels)
    return log_session(session, rec, frames_logged=frames, mel_pass=mel_pass)

"""One bag tuned live in a recording: the three parts of ``contact-viewer tune`` put together.

* the session model (``session.tuning.TuningSession``): commands in, intervals and
  thresholds out, every change saved;
* the viewer side (``viewer.generations.GenerationLogger``): each generation of thresholds
  and intervals on its own entities, logged once, and the layout that shows the current one
  and the previous one;
* the viewer's time cursor (``viewer.cursor.ViewerCursor``), where edits act.

The command-line front end (``cli.tune_commands``, ``cli.tune_ui``) drives a :class:`LiveTune`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr

from contact_viewer.bag.roles import StreamRoles
from contact_viewer.labels.values import utc_now
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.tuning import TuningSession, prepare_tuning
from contact_viewer.viewer.bag_view import BagView, FramePass, log_session, open_logged
from contact_viewer.viewer.cursor import ViewerCursor
from contact_viewer.viewer.frame_budget import LIVE_FRAME_BUDGET_BYTES
from contact_viewer.viewer.generations import GenerationLogger, LayoutMaker

if TYPE_CHECKING:
    from rerun.experimental import ViewerClient

    from contact_viewer.viewer.layout import TuneLayout


@dataclass
class LiveTune:
    """A tune session shown in a recording.

    Attributes:
        session: the session model.
        view: what was logged (``session.warnings`` are the caller's to print).
        logger: shows each generation (a listener of ``session``).
        rec: the recording.
        cursor: the viewer's time cursor, or None without a viewer (``--save``).
        notes: what the user should read (the label file used or created, ...).
        open_s: where the time cursor was put at open, seconds from the bag's start: the
            first camera frame's time (so the camera shows a frame), 0 without frames.
    """

    session: TuningSession
    view: BagView
    logger: GenerationLogger
    rec: rr.RecordingStream
    cursor: ViewerCursor | None
    notes: list[str]
    open_s: float = 0.0
    frames: FramePass | None = None

    def end_frames(self, *, wait: bool) -> list[str]:
        """End the camera frames' pass (``frames``): wait for it (a saved recording gets
        every frame), or stop it at the next frame (a viewer has what it showed); returns
        what it noticed, for the user."""
        if self.frames is None:
            return []
        if wait:
            self.frames.wait()
        else:
            self.frames.stop()
        notes = list(self.frames.warnings)
        if self.frames.error is not None:
            notes.append(f"camera frames stopped after {self.frames.count}: "
                         f"{self.frames.error}")
        if self.frames.rec is not self.rec:
            with contextlib.suppress(Exception):
                self.frames.rec.flush(timeout_sec=5.0)
            self.frames.rec.disconnect()
        return notes

    def close(self) -> None:
        """Flush the recording (the label file is saved after every change already)."""
        with contextlib.suppress(Exception):
            self.rec.flush(timeout_sec=5.0)


def open_live_tune(bag: Path, rec: rr.RecordingStream, *,
                   settings: SessionSettings | None = None, user: str | None = None,
                   client: ViewerClient | None = None, raw_images: bool = False,
                   on_roles: Callable[[StreamRoles], None] | None = None,
                   layout: LayoutMaker | None = None,
                   clock: Callable[[], str] = utc_now,
                   frames_to: rr.RecordingStream | None = None,
                   frames_budget_bytes: int | None = None,
                   omit: frozenset[str] = frozenset(),
                   on_frames: Callable[[FramePass], None] | None = None) -> LiveTune:
    """Read ``bag`` into ``rec`` (``viewer.bag_view``) and start tuning it there.

    Args:
        bag: the bag (ROS 1 file, ROS 2 folder, .mcap, .db3).
        rec: the recording to log into (its sinks already set).
        settings: how to read and analyse the bag and where its label file is
            (``labels_dir``); parameters and class come from the label file when there is one.
        user: name recorded with each edit (default: the login name).
        client: a connected ``rerun.experimental.ViewerClient`` showing ``rec``, for the
            time cursor; None uses the last ``goto``.
        raw_images: log raw frames uncompressed instead of JPEG.
        on_roles: told the chosen topics before the bag is read (the CLI sends its layout).
        layout: makes the layout for (current generation, previous generation), sent after
            each change (``blueprints.build(..., tune=...)``); None sends none.
        clock: ISO-8601 UTC time of each edit (tests pass a fixed one).
        frames_to: where the camera frames go in a pass of their own, on a thread, once the
            session is open (:class:`~contact_viewer.viewer.bag_view.FramePass`: a
            30-minute take is tunable after its audio and force are read); best
            ``viewer.sinks.companion_stream(rec, url)``. None: logged into ``rec`` while
            the bag is read, before the session opens.
        frames_budget_bytes: the frames' pass thins them to that many bytes over the take
            (for a live viewer: ``viewer.frame_budget``); None logs every frame.
        omit: entities left out of the recording (``log_session``'s ``omit``: for a live
            viewer, what its layout shows nowhere, ``TuneLayout.unshown``).
        on_frames: told (on the frames' thread) once they are all logged.

    Raises:
        LabelFileError: the label file is corrupt, from a newer schema or of another bag
            (it is never overwritten; checked before the bag is read).
        BagError, StreamError: the bag cannot be read, or it has no audio to tune.
    """
    opening = prepare_tuning(bag, settings)
    # The bag's session checks the file against this reading of the audio (recomputing its
    # automatic intervals when it was made from another one).
    bag_session, frames, mel_pass = open_logged(
        opening.bag, rec, opening.settings, raw_images=raw_images, on_roles=on_roles,
        labels=opening.stored_labels, saves_labels=True, frames=frames_to is None)
    view = log_session(bag_session, rec, frames_logged=frames, mel_pass=mel_pass, omit=omit)
    session = TuningSession(bag_session, opening, user=user, clock=clock)
    logger = GenerationLogger(rec, session.timebase,
                              smoothing_s=opening.settings.analysis.params.smoothing_s,
                              layout=layout)
    logger.show(session.generation)
    session.listeners.append(logger)
    notes = list(session.notes)
    open_s = first_frame_s(bag_session)
    cursor = None
    if client is not None:
        cursor = ViewerCursor(client, rec.get_recording_id() or "", session.timebase)
        if cursor.wait_for_recording():
            cursor.seek(open_s)
        else:
            notes.append("the viewer does not list the recording yet; the time cursor falls "
                         "back to the last goto")
    frame_pass = (FramePass(bag_session, frames_to, raw_images=raw_images,
                            budget_bytes=frames_budget_bytes, on_done=on_frames)
                  if frames_to is not None else None)
    return LiveTune(session, view, logger, rec, cursor, notes, open_s, frame_pass)


def live_viewer_limits(layout: TuneLayout, *, all_frames: bool = False
                       ) -> tuple[int | None, frozenset[str]]:
    """What a live viewer showing ``layout`` is spared, as :func:`open_live_tune`'s
    ``frames_budget_bytes`` and ``omit``: the camera frames thinned to
    ``viewer.frame_budget.LIVE_FRAME_BUDGET_BYTES`` (None with ``all_frames``), and the
    entities the layout shows nowhere (``TuneLayout.unshown``). A saved recording is spared
    nothing: (None, frozenset())."""
    return (None if all_frames else LIVE_FRAME_BUDGET_BYTES), layout.unshown()


def first_frame_s(session: BagSession) -> float:
    """The primary camera's first frame, seconds from the bag's start (0 without frames):
    where tune puts the cursor at open, so the camera view is not empty."""
    times = session.data.image_times_ns
    return max(0.0, session.timebase.to_s(int(times[0]))) if len(times) else 0.0

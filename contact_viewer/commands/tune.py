"""``tune``: one bag's thresholds and intervals, tuned live in a viewer (``contact-viewer tune``).

:func:`open_tune` starts the viewer the settings name (``viewer.sinks.open_live``: a native one
on 127.0.0.1, headless without a display; a running one; or none, the recording going to an
.rrd file), reads the
bag into a recording there with the tune layout (``viewer.layout.TuneLayout``, sent again
after every change) and returns a :class:`TuneRun`: the live session (``viewer.tune.LiveTune``), which a
front end drives (``cli.tune_commands``, ``cli.tune_ui``), and the viewer, which
:meth:`TuneRun.close` ends. Parameters given on the command line win over the label file's:
:attr:`TuneRun.pending` holds those that differ, for the front end to set (one undoable
change).
"""

from __future__ import annotations

import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

from contact_viewer.commands.common import report_opening
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError
from contact_viewer.fsio import check_writable
from contact_viewer.session.edit_lock import EditLock, take_edit_lock

if TYPE_CHECKING:

    from contact_viewer.viewer.process import ViewerProcess
    from contact_viewer.viewer.tune import LiveTune


@dataclass(frozen=True)
class TuneViewer:
    """Where the tune recording is shown. At most one of ``connect``, ``headless``, ``save``;
    none = start the native viewer (headless when there is no display).

    Attributes:
        connect: the gRPC URL of a running viewer (``rerun+http://127.0.0.1:9876/proxy``).
        headless: start the viewer headless even when there is a display.
        save: no viewer: write the recording to this .rrd (the time cursor is the last goto).
        bind: the address the started viewer listens on.
        port: the started viewer's gRPC port (None: a free one).
        blueprint: the layout, ``audio`` or ``default`` (see ``viewer.layout.TuneLayout``).
        all_frames: send a viewer every camera frame; by default a long take's are thinned
            to ``viewer.frame_budget.LIVE_FRAME_BUDGET_BYTES`` (a saved recording keeps
            every frame).
    """

    connect: str | None = None
    headless: bool = False
    save: Path | None = None
    bind: str = "127.0.0.1"
    port: int | None = None
    blueprint: str = "audio"
    all_frames: bool = False

    def __post_init__(self) -> None:
        chosen = [n for n, on in (("connect", self.connect is not None),
                                  ("headless", self.headless), ("save", self.save is not None))
                  if on]
        if len(chosen) > 1:
            raise ConfigError(f"choose one viewer, not {' and '.join(chosen)}")


@dataclass(frozen=True)
class TuneSettings:
    """Everything ``tune`` needs besides the bag.

    Attributes:
        bags: reading, segmentation and the labels folder.
        viewer: where the recording is shown.
        user: name recorded with each edit (None: the login name).
        explicit: parameters given on the command line (they win over the label file's).
    """

    bags: BagSettings = field(default_factory=BagSettings)
    viewer: TuneViewer = field(default_factory=TuneViewer)
    user: str | None = None
    explicit: Mapping[str, float] = field(default_factory=dict)


@dataclass
class TuneRun:
    """A tune session in its viewer (a context manager: leaving it closes both).

    Attributes:
        live: the session, its generations in the recording and the viewer's cursor.
        viewer: the viewer process started, or None (``connect``, ``save``, no viewer).
        pending: parameters given on the command line that differ from the label file's.
        lock: the label file's edit lock, held until :meth:`close` (one editor a label file,
            ``annotate`` included).
    """

    live: LiveTune
    viewer: ViewerProcess | None
    pending: dict[str, float]
    lock: EditLock | None = None
    progress: Progress | None = None
    saving: bool = False

    def close(self) -> None:
        """End the camera frames' pass (waited for when saving: the .rrd gets every frame;
        stopped otherwise), flush and disconnect the recording, end the viewer this run
        started and release the label file's lock."""
        from contact_viewer.viewer.sinks import close_live

        try:
            for note in self.live.end_frames(wait=self.saving):
                if self.progress is not None:
                    self.progress.warn(note)
            close_live(self.live.rec, self.viewer)
        finally:
            if self.lock is not None:
                self.lock.release()

    def __enter__(self) -> TuneRun:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def open_tune(bag: Path, settings: TuneSettings | None = None, *,
              progress: Progress | None = None) -> TuneRun:
    """Start the viewer, read ``bag`` into a recording there and start tuning it.

    ``progress`` is told where the recording goes (notes) and what reading the bag noticed
    (warnings) as it happens.

    Raises:
        BagError, StreamError: the bag cannot be read, or it has no audio to tune.
        LabelFileError: its label file is corrupt, foreign or newer (never overwritten), or
            another editor (``tune`` or ``annotate``) holds it.
        ConfigError: an unknown layout, or no noise reference for ``--denoise reference``.
        ViewerError: the viewer cannot be started or reached.
        OutputError: ``--save`` or the label folder cannot be written (before any work).
    """
    import rerun as rr

    from blueprints import paths
    from contact_viewer.bag.open import check_path
    from contact_viewer.session.label_file import find_label_file
    from contact_viewer.viewer.layout import TuneLayout
    from contact_viewer.viewer.sinks import close_live, companion_stream, open_live
    from contact_viewer.viewer.tune import live_viewer_limits, open_live_tune

    settings = settings or TuneSettings()
    progress = progress or Progress()
    bag = Path(bag)
    check_path(bag)
    if settings.viewer.save is not None:
        check_writable(settings.viewer.save)
    settings.bags.check_labels_dir()
    session_settings = settings.bags.session_for(bag)
    layout = TuneLayout(settings.viewer.blueprint)  # a bad name fails before any work
    lock = take_edit_lock(find_label_file(bag, session_settings.labels_dir), "tune")
    rec = rr.RecordingStream(paths.APP_ID, recording_id=f"tune-{uuid.uuid4()}")
    choice = settings.viewer
    viewer = None
    frames_to = None
    try:
        out = open_live(rec, save=choice.save, connect=choice.connect,
                        headless=choice.headless, bind=choice.bind, port=choice.port)
        viewer = out.viewer
        for note in out.notes:
            progress.note(note)
        for warning in out.warnings:
            progress.warn(warning)
        rec.send_recording_name(f"{bag.name} (tune)")
        rec.set_log_time_enabled(False)
        # The frames follow the opened session, on a stream of their own to a viewer
        # (thinned to a budget: a viewer holds every frame it gets), all into a file.
        # A live viewer is sent neither what its layout shows nowhere.
        budget, omit = None, frozenset[str]()
        if out.url is not None:
            frames_to = companion_stream(rec, out.url)
            budget, omit = live_viewer_limits(layout, all_frames=choice.all_frames)
        elif choice.save is not None:
            frames_to = rec
        live = open_live_tune(bag, rec, settings=session_settings, user=settings.user,
                              client=out.client, layout=layout if out.shown else None,
                              on_roles=(lambda roles: layout.send_first(rec, roles))
                              if out.shown else None, frames_to=frames_to,
                              frames_budget_bytes=budget, omit=omit,
                              on_frames=lambda done: progress.note(
                                  f"camera frames: {done.describe()}"))
    except BaseException:
        try:
            if frames_to is not None and frames_to is not rec:
                frames_to.disconnect()
            close_live(rec, viewer)
        finally:
            lock.release()
        raise
    return TuneRun(live, viewer, report_opening(live, settings.explicit, progress), lock,
                   progress=progress, saving=choice.save is not None)

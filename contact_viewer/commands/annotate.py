"""``annotate``: one bag's tune session in a local web page (``contact-viewer annotate``).

:func:`open_annotate` checks the bag and its label file, takes the label file's lock (a
second ``annotate`` of the bag opens read-only), starts the recording's gRPC server and the
page server, both on 127.0.0.1, and returns an :class:`AnnotateRun` whose page is
already served (showing "reading ..."). :meth:`AnnotateRun.load` then reads the bag into the
recording and starts the session: the same ``viewer.tune.open_live_tune`` as ``tune``, with
the same layout, edits, history and label file. :meth:`AnnotateRun.close` stops both
servers and releases the lock; every change was saved when it was made.
"""

from __future__ import annotations

import contextlib
import dataclasses
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

from contact_viewer.annotate.controller import AnnotatePage
from contact_viewer.commands.common import report_opening
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ViewerError
from contact_viewer.session.edit_lock import EditLock
from contact_viewer.viewer.layout import TuneLayout
from contact_viewer.viewer.process import LOOPBACK

if TYPE_CHECKING:
    import rerun as rr

    from contact_viewer.annotate.server import AnnotateServer
    from contact_viewer.session.tuning import TuneOpening
    from contact_viewer.viewer.bag_view import BagView
    from contact_viewer.viewer.tune import LiveTune

@dataclass(frozen=True)
class AnnotateSettings:
    """Everything ``annotate`` needs besides the bag.

    Attributes:
        bags: reading, segmentation and the labels folder.
        port: the page's port (0: a free one).
        grpc_port: the recording's gRPC port (None: a free one). Both ports are bound before
            the bag is read; one in use is a ViewerError naming it.
        blueprint: the layout, ``audio`` or ``default`` (as ``tune``).
        user: name recorded with each edit (None: the login name).
        explicit: parameters given on the command line (they win over the label file's).
        memory_limit: what the gRPC server keeps for pages that connect later (Rerun's
            ``server_memory_limit``: ``"512MiB"``, ``"25%"`` of RAM; the oldest data goes
            first). Bounded, not a share of RAM: the served recording of a 30-minute bag is
            ~3 GB, and a page open while it is read gets all of it anyway.
        copy_dir: a folder where each bag's recording is also written, as it is served
            (``BAG.rrd``; tests read back what the page was sent); None: none.
    """

    bags: BagSettings = field(default_factory=BagSettings)
    port: int = 0
    grpc_port: int | None = None
    blueprint: str = "audio"
    user: str | None = None
    explicit: Mapping[str, float] = field(default_factory=dict)
    memory_limit: str = "512MiB"
    copy_dir: Path | None = None


@dataclass
class AnnotateRun:
    """A served page and its recording (a context manager: leaving it closes both).

    Attributes:
        bag: the bag.
        settings: the settings.
        opening: the label file, read before the bag.
        page: the page's state and actions.
        server: the page server (serving).
        rec: the recording (its gRPC server on 127.0.0.1).
        grpc_url: the recording's address.
        lock: the label file's lock (not held: this run is read-only).
        live: the tune session once :meth:`load` has read the bag (None read-only).
        model: the layouts show a model's prediction and error lanes (set before
            :meth:`load`; the caller logs them, ``viewer.predictions``).
        view: what :meth:`load` logged (the bag's session), or None before.
        on_logged: called with this run once the bag is logged, before the page is ready
            (the dataset page logs the model's lanes there), or None.
    """

    bag: Path
    settings: AnnotateSettings
    opening: TuneOpening
    page: AnnotatePage
    server: AnnotateServer
    rec: rr.RecordingStream
    grpc_url: str
    lock: EditLock
    live: LiveTune | None = None
    read_only: str | None = None
    model: bool = False
    view: BagView | None = None
    on_logged: Callable[[AnnotateRun], None] | None = None

    @property
    def url(self) -> str:
        """The page's address (with its token)."""
        return self.server.url

    def load(self, progress: Progress | None = None) -> None:
        """Read the bag into the recording and start the session (or the read-only view).

        Raises:
            BagError, StreamError: the bag cannot be read, or it has no audio.
            LabelFileError: the label file cannot be written.
            (The page shows the message too: :meth:`AnnotatePage.failed`.)
        """
        from contact_viewer.errors import ContactViewerError

        progress = progress or Progress()
        try:
            if self.read_only is None:
                self._load_session(progress)
            else:
                self._load_view(self.read_only)
        except ContactViewerError as err:
            self.page.failed(str(err))
            raise

    def _load_session(self, progress: Progress) -> None:
        from contact_viewer.viewer.sinks import companion_stream
        from contact_viewer.viewer.tune import live_viewer_limits, open_live_tune

        layout = TuneLayout(self.settings.blueprint, model=self.model)
        # The frames follow the opened session (as tune's): on a stream of their own to
        # the recording's server, thinned to a budget (the page's viewer holds every frame
        # it gets), or all into the recording itself when it is also copied to disk (one
        # file takes one stream). The page's viewer alone is sent nothing its layout does not
        # show.
        live_frames = self.settings.copy_dir is None
        frames_to = companion_stream(self.rec, self.grpc_url) if live_frames else self.rec
        budget, omit = live_viewer_limits(layout) if live_frames else (None, frozenset[str]())
        try:
            live = open_live_tune(self.bag, self.rec,
                                  settings=self.opening.settings, user=self.settings.user,
                                  layout=layout,
                                  on_roles=lambda roles: layout.send_first(self.rec, roles),
                                  frames_to=frames_to, frames_budget_bytes=budget,
                                  omit=omit,
                                  on_frames=lambda done: progress.note(
                                      f"camera frames: {done.describe()}, "
                                      f"{done.finished_s or 0.0:.1f} s after the page was "
                                      "ready"))
        except BaseException:
            if frames_to is not self.rec:
                frames_to.disconnect()
            raise
        self.live, self.view = live, live.view
        pending = report_opening(live, self.settings.explicit, progress)
        if pending:  # the command line's parameters win: one undoable change
            change = live.session.set_params(pending)
            progress.note(change.what)
        if self.on_logged is not None:
            self.on_logged(self)
        self.page.ready(live.session)

    def _load_view(self, reason: str) -> None:
        from contact_viewer.session.label_file import StoredLabels
        from contact_viewer.viewer.bag_view import log_session, open_logged
        from contact_viewer.viewer.layout import layout_sender

        settings = self.opening.settings
        stored = self.opening.stored
        labels = StoredLabels(self.opening.label_path, stored) if stored else None

        send_layout = layout_sender(self.rec, self.settings.blueprint, model=self.model)
        session, frames, mel_pass = open_logged(self.bag, self.rec, settings,
                                                on_roles=send_layout, labels=labels)
        self.view = log_session(session, self.rec, frames_logged=frames, mel_pass=mel_pass)
        if self.on_logged is not None:
            self.on_logged(self)
        self.rec.flush()
        self.page.view_only({
            "duration_s": float(session.data.duration_s),
            "start_ns": int(session.timebase.to_ns(0.0)),
            "intervals": [dataclasses.asdict(s) for s in session.segments],
            "label": session.analysis.label, "saved": True,
        }, reason)

    def close(self, *, keep_server: bool = False) -> None:
        """End the camera frames' pass (waited for when the recording is copied to disk,
        stopped otherwise), stop the page server (unless ``keep_server``: the dataset page
        opens another bag on it), flush and disconnect the recording, release the lock."""
        if self.live is not None:
            self.live.end_frames(wait=self.settings.copy_dir is not None)
        if not keep_server:
            self.server.close()
        with contextlib.suppress(Exception):
            self.rec.flush(timeout_sec=5.0)
        self.rec.disconnect()
        self.lock.release()

    def __enter__(self) -> AnnotateRun:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def open_annotate(bag: Path, settings: AnnotateSettings | None = None) -> AnnotateRun:
    """Check ``bag`` and its label file, take the lock and serve the page (bag not read yet).

    Raises:
        BagError: the bag is missing or not a bag.
        LabelFileError: its label file is corrupt, foreign or newer (never overwritten).
        ConfigError: an unknown layout, or the web viewer (``rerun-notebook``) missing.
        ViewerError: a port cannot be bound (in use: named, with the option that sets it).
        OutputError: ``--labels-dir`` cannot be written.
    """
    from contact_viewer.bag.open import check_path

    settings = settings or AnnotateSettings()
    check_path(Path(bag))
    settings.bags.check_labels_dir()
    server = open_server(settings)
    try:
        run = attach_bag(bag, settings, server)
    except BaseException:
        server.close()
        raise
    server.start()
    return run


def open_server(settings: AnnotateSettings, page: AnnotatePage | None = None) -> AnnotateServer:
    """The page server (not serving yet), on ``settings.port``.

    Raises:
        ConfigError: an unknown layout, or the web viewer (``rerun-notebook``) missing.
        ViewerError: the port cannot be bound (named, with the option that sets it).
    """
    from contact_viewer.annotate.assets import viewer_static_dir
    from contact_viewer.annotate.server import AnnotateServer

    TuneLayout(settings.blueprint)  # a bad name fails before any work
    viewer_dir = viewer_static_dir()
    page = page or AnnotatePage(Path(), None, timelines=viewer_timelines())
    try:
        return AnnotateServer(page, viewer_dir, port=settings.port)
    except ViewerError as err:
        raise ViewerError(f"cannot serve the page: {err}; {_choose('--port', settings.port)}"
                          ) from err


def viewer_timelines() -> dict[str, str]:
    """The viewer's timelines the page may see (``AnnotatePage``'s ``timelines``)."""
    from blueprints import paths

    return {paths.TIMELINE: "timestamp", paths.SECONDS_TIMELINE: "duration"}


def attach_bag(bag: Path, settings: AnnotateSettings, server: AnnotateServer) -> AnnotateRun:
    """Serve ``bag`` on ``server`` (its page replaced): read its label file, take its lock
    (held elsewhere: read-only), start its recording's gRPC server (bag not read yet).

    Raises:
        BagError, LabelFileError, ViewerError: as :func:`open_annotate`.
    """
    import rerun as rr

    from blueprints import paths
    from contact_viewer.bag.open import check_path
    from contact_viewer.session.tuning import prepare_tuning
    from contact_viewer.viewer.sinks import serve_recording

    bag = Path(bag)
    check_path(bag)
    opening = prepare_tuning(bag, settings.bags.session_for(bag))
    page = AnnotatePage(bag, opening.label_path, timelines=viewer_timelines())
    lock = EditLock(opening.label_path, what=f"annotate, page on port {server.port}")
    try:
        holder = lock.acquire()
        read_only = None if holder is None else (
            f"{opening.label_path} is being edited by {holder.describe()}; this page only shows it")
        rec = rr.RecordingStream(paths.APP_ID, recording_id=f"annotate-{uuid.uuid4()}")
        rec.set_log_time_enabled(False)
        try:  # checked before and after Rerun's server binds it (viewer.sinks)
            grpc_url = serve_recording(
                rec, port=settings.grpc_port or None, memory_limit=settings.memory_limit,
                allow_origin=f"http://{LOOPBACK}:{server.port}",
                also=() if settings.copy_dir is None else (
                    rr.FileSink(str(Path(settings.copy_dir) / f"{bag.name}.rrd")),))
        except ViewerError as err:
            raise ViewerError(f"cannot serve the recording: {err}; "
                              f"{_choose('--grpc-port', settings.grpc_port)}") from err
        rec.send_recording_name(f"{bag.name} (annotate)")
    except BaseException:
        lock.release()
        raise
    if read_only is not None:
        page.read_only_reason = read_only
    server.page, server.grpc_url = page, grpc_url
    return AnnotateRun(bag, settings, opening, page, server, rec, grpc_url, lock,
                       read_only=read_only)


def _choose(flag: str, given: int | None) -> str:
    """The hint after a port that cannot be bound."""
    return f"choose a free one with {flag}" + (f" or leave {flag} out" if given else "")

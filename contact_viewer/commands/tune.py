"""``tune``: one bag's thresholds and intervals, tuned live in a viewer (``contact-viewer tune``).

:func:`open_tune` starts the viewer the settings name (a native one on 127.0.0.1, headless
without a display; a running one; or none, the recording going to an .rrd file), reads the
bag into a recording there with the tune layout (:class:`TuneLayout`, sent again after every
change) and returns a :class:`TuneRun`: the live session (``viewer.tune.LiveTune``), which a
front end drives (``cli.tune_commands``, ``cli.tune_ui``), and the viewer, which
:meth:`TuneRun.close` ends. Parameters given on the command line win over the label file's:
:attr:`TuneRun.pending` holds those that differ, for the front end to set (one undoable
change).
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError, OutputError, ViewerError
from contact_viewer.fsio import check_writable
from contact_viewer.session.edit_lock import EditLock, take_edit_lock

if TYPE_CHECKING:
    import rerun as rr

    from contact_viewer.bag.roles import StreamRoles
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
        blueprint: the layout, ``audio`` or ``default`` (see :class:`TuneLayout`).
    """

    connect: str | None = None
    headless: bool = False
    save: Path | None = None
    bind: str = "127.0.0.1"
    port: int | None = None
    blueprint: str = "audio"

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


class TuneLayout:
    """The layout ``name`` for ``tune``, made for the generations shown (``blueprints.build(...,
    tune=...)``); a ``viewer.generations.LayoutMaker``.

    Raises:
        ConfigError: ``name`` is not a layout name (a ``.rbl`` file cannot show the current
            generation: tune sends its layout again after every change).
    """

    def __init__(self, name: str, *, model: bool = False) -> None:
        import blueprints

        if name not in blueprints.LAYOUTS:
            why = (" (tune sends its layout again after every change, to show the current "
                   "generation of thresholds and intervals; a .rbl file cannot do that)"
                   if name.endswith(".rbl") else "")
            raise ConfigError(f"unknown blueprint {name!r} for tune; known: "
                              f"{', '.join(blueprints.LAYOUTS)}{why}")
        self.name = name
        self.model = model  # the model's prediction and error lanes too
        self.cameras: list[str] = []

    def send_first(self, rec: rr.RecordingStream, roles: StreamRoles) -> None:
        """A roles sink: the layout for the bag's cameras, sent before the bag is read."""
        from blueprints import paths

        self.cameras = [paths.camera(t) for t in roles.cameras]
        # (generation 0 in the previous view too: see ``viewer.generations``)
        rec.send_blueprint(self(0, 0, ()), make_active=True, make_default=True)

    def __call__(self, current: int, previous: int | None,
                 moved: tuple[str, ...] | None = None) -> Any:
        """The layout showing generation ``current``, ``previous`` beside it and, of the
        previous generation's thresholds, those in ``moved`` (None: both)."""
        import blueprints
        from blueprints import paths

        shown = paths.THRESHOLD_NAMES if moved is None else moved
        generations = blueprints.TuneGenerations(current, previous,
                                                 previous_thresholds=tuple(shown))
        return blueprints.build(self.name, self.cameras, model=self.model, tune=generations)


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

    def close(self) -> None:
        """Flush and disconnect the recording; end the viewer this run started; release
        the label file's lock."""
        try:
            close_recording(self.live.rec, self.viewer)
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
    from contact_viewer.viewer.tune import open_live_tune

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
    viewer, client = None, None
    try:
        viewer, client, shown = _open_viewer(rec, settings.viewer, progress)
        rec.send_recording_name(f"{bag.name} (tune)")
        rec.set_log_time_enabled(False)
        live = open_live_tune(bag, rec, settings=session_settings, user=settings.user,
                              client=client, layout=layout if shown else None,
                              on_roles=(lambda roles: layout.send_first(rec, roles))
                              if shown else None)
    except BaseException:
        try:
            close_recording(rec, viewer)
        finally:
            lock.release()
        raise
    return TuneRun(live, viewer, report_opening(live, settings.explicit, progress), lock)


def report_opening(live: LiveTune, explicit: Mapping[str, float], progress: Progress
                   ) -> dict[str, float]:
    """Tell ``progress`` what opening the session noticed (the reading's, the analysis' and
    the label file's warnings; the audio's reading, e.g. ``audio: F32LE 44100 Hz 2 ch from
    /audio (sounddevice_ros), receive clock (stamp end), ...``; its notes); return the
    parameters of ``explicit`` (given on the command line) that differ from the session's,
    for one undoable change."""
    for warning in live.session.warnings:
        progress.warn(warning)
    if live.session.reading is not None:
        progress.note(f"audio: {live.session.reading.describe()}")
    for note in live.notes:
        progress.note(note)
    params = live.session.params
    return {k: v for k, v in explicit.items() if getattr(params, k) != v}



def close_recording(rec: rr.RecordingStream, viewer: ViewerProcess | None) -> None:
    """Flush and disconnect ``rec``; end ``viewer`` (when one was started)."""
    with contextlib.suppress(Exception):
        rec.flush(timeout_sec=5.0)
    rec.disconnect()
    if viewer is not None:
        viewer.close()


def _open_viewer(rec: rr.RecordingStream, choice: TuneViewer, progress: Progress
                 ) -> tuple[ViewerProcess | None, Any, bool]:
    """Point ``rec`` where ``choice`` says; (viewer started, ``ViewerClient`` or None,
    whether the recording is shown or saved: a recording nothing shows takes no layout)."""
    from contact_viewer.viewer.process import ViewerProcess, connect_client
    from contact_viewer.viewer.sinks import has_display

    if choice.save is not None:
        try:
            check_writable(choice.save).parent.mkdir(parents=True, exist_ok=True)
            rec.save(choice.save)
        except (RuntimeError, OSError) as err:
            raise OutputError(f"cannot be written: {err}", path=choice.save) from err
        progress.note(f"no viewer: recording to {choice.save}; the time cursor is the last goto")
        return None, None, True
    if choice.connect:
        client = connect_client(choice.connect, timeout_s=15.0)
        rec.connect_grpc(choice.connect)
        progress.note(f"viewer at {choice.connect}")
        return None, client, True
    headless = choice.headless or not has_display()
    if headless and not choice.headless:
        progress.note("no display (DISPLAY and WAYLAND_DISPLAY are unset): starting the viewer "
                      "headless; connect to it with `rerun --connect URL` to look")
    try:
        viewer = ViewerProcess(headless=headless, bind=choice.bind, port=choice.port,
                               detach=not headless).start()
    except ViewerError as err:
        if not headless:
            raise
        progress.warn(f"{err}; tuning without a viewer (the time cursor is the last goto)")
        # Nothing will show it: no sink at all, so what is logged is dropped, not kept in
        # memory generation after generation (--save streams it to a file instead).
        rec.set_sinks()
        return None, None, False
    rec.connect_grpc(viewer.url)
    kind = "headless viewer" if headless else "viewer"
    progress.note(f"{kind} at {viewer.url} (pid {viewer.pid})")
    return viewer, viewer.client, True

"""``view``: bags into Rerun, one recording each (``contact-viewer BAG...``).

:func:`view_bags` opens the output (a native viewer, .rrd files, a served web viewer or a
running viewer), logs every bag into its own recording and returns what it showed: the
.rrd files written, and per bag what was logged. ``ViewerOutput`` is also the output of
``evaluate`` and ``demo``.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from contact_viewer.commands.common import discover
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError, ContactViewerError
from contact_viewer.model.device import EncoderRuntime

if TYPE_CHECKING:
    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.viewer.bag_view import BagView
    from contact_viewer.viewer.layout import LayoutSender
    from contact_viewer.viewer.predictions import ModelHook
    from contact_viewer.viewer.sinks import Output, Sinks

#: What a command does with a bag's label file it cannot use: ``fallback`` = one warning,
#: the automatic intervals shown (``view``); ``use`` = the bag fails (``evaluate``).
LabelPolicy = Literal["use", "fallback"]


@dataclass(frozen=True)
class ViewerOutput:
    """Where recordings go, and how they are shown.

    At most one of ``save``, ``serve`` and ``connect``; none = start the native viewer
    (listening on 127.0.0.1 port ``port``, or the viewer already listening there), or,
    without a display, save .rrd files in the current folder (``evaluate``: in its ``out``).

    Attributes:
        save: the .rrd file of one bag, or the folder of one .rrd per bag.
        serve: serve a web viewer (``bind``, ``port`` for gRPC, ``web_port``) until Ctrl-C.
        connect: the gRPC URL of a running viewer (``rerun+http://127.0.0.1:9876/proxy``).
        bind: the address ``serve`` listens on.
        port: gRPC port of the viewer started (or found running) or served.
        web_port: the web viewer's port for ``serve``.
        blueprint: layout name (``default``, ``audio``) or a .rbl file.
        raw_images: log raw camera frames as they are (default: JPEG, quality 85).
    """

    save: Path | None = None
    serve: bool = False
    connect: str | None = None
    bind: str = "127.0.0.1"
    port: int = 9876
    web_port: int = 9090
    blueprint: str = "default"
    raw_images: bool = False

    def __post_init__(self) -> None:
        chosen = [n for n, on in (("save", self.save is not None), ("serve", self.serve),
                                  ("connect", self.connect is not None)) if on]
        if len(chosen) > 1:
            raise ConfigError(f"choose one output, not {' and '.join(chosen)}")

    def output(self) -> Output:
        """The :class:`~contact_viewer.viewer.sinks.Output` these settings name."""
        from contact_viewer.viewer.sinks import Output

        if self.save is not None:
            return Output(mode="save", save_path=Path(self.save))
        if self.serve:
            return Output(mode="serve", bind=self.bind, grpc_port=self.port,
                          web_port=self.web_port)
        if self.connect is not None:
            return Output(mode="connect", url=self.connect)
        return Output(mode="spawn", grpc_port=self.port)


@dataclass(frozen=True)
class ViewCommandSettings:
    """What ``view`` needs besides the bags.

    Attributes:
        output: where the recordings go.
        session: reading, segmentation, noise references, label files.
        model: a trained model directory whose predictions are shown too, or None.
        runtime: device, batch size and precision of a fusion model's encoders.
        at_s: open with the time cursor at this many seconds from each bag's first message
            (the ``bag_seconds`` timeline; ``--at``), or None.
    """

    output: ViewerOutput = field(default_factory=ViewerOutput)
    session: BagSettings = field(default_factory=BagSettings)
    model: Path | None = None
    runtime: EncoderRuntime = field(default_factory=EncoderRuntime)
    at_s: float | None = None

    def __post_init__(self) -> None:
        if self.at_s is not None and not math.isfinite(self.at_s):
            raise ConfigError(f"--at {self.at_s} must be a finite time in seconds")


@dataclass(frozen=True)
class ShownBag:
    """One bag as logged.

    Attributes:
        bag: the bag.
        recording: the .rrd file it was saved to, or None (sent to a viewer).
        duration_s: its length, seconds from the first to the last message.
        frames: camera frames logged.
        contact_intervals: contact intervals shown.
        label: the bag's class.
        label_file: the label file whose intervals are shown, or None (automatic ones).
        seconds: wall time of reading and logging, s.
        predictions: the model's predictions (with ``model``), or None.
    """

    bag: Path
    recording: Path | None
    duration_s: float
    frames: int
    contact_intervals: int
    label: str
    label_file: Path | None
    seconds: float
    predictions: BagPredictions | None = None


@dataclass
class ViewResult:
    """What ``view`` did.

    Attributes:
        recordings: the .rrd files written (empty when sent to a viewer).
        shown: each bag logged, in order.
        failures: the bags (and folders holding none) that could not be shown.
        serving: where the web viewer was served (``serve``), or None.
    """

    recordings: list[Path] = field(default_factory=list)
    shown: list[ShownBag] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    serving: str | None = None

    @property
    def exit_status(self) -> int:
        return worst_status(self.failures)


def model_hook(model_dir: Path | None, runtime: EncoderRuntime | None = None,
               progress: Progress | None = None) -> ModelHook | None:
    """The model of ``model_dir`` to show, or None; loading it checks the directory before
    any bag is read (ModelError). Device options a features model ignores are a warning to
    ``progress`` (``model.device.unused_runtime``)."""
    if model_dir is None:
        return None
    from contact_viewer.model import ModelCache, load_model
    from contact_viewer.model.device import unused_runtime
    from contact_viewer.segments.classes import CLASSES
    from contact_viewer.viewer.predictions import ModelHook

    model = load_model(model_dir, classes=CLASSES, runtime=runtime)
    if progress is not None and runtime is not None \
            and (unused := unused_runtime(model.config.kind, runtime)):
        progress.warn(f"{model_dir}: {unused}")
    return ModelHook(model=model, cache=ModelCache())


def open_sinks(output: ViewerOutput, n_recordings: int, progress: Progress,
               headless_dir: Path | None = None) -> Sinks:
    """Start the output (a server or viewer that cannot start fails here, ViewerError; a
    ``save`` file or folder that cannot be written, OutputError) and report its notes (no
    display: saving in ``headless_dir``, default the current folder, instead)."""
    from contact_viewer.viewer.sinks import Sinks

    sinks = Sinks(output.output(), n_recordings, headless_dir)
    for note in sinks.notes:
        progress.warn(note)
    sinks.notes.clear()
    return sinks


def show_bag(bag: Path, sinks: Sinks, output: ViewerOutput, session: BagSettings, *,
             hook: ModelHook | None = None, label_policy: LabelPolicy = "fallback",
             at_s: float | None = None, progress: Progress | None = None) -> BagView:
    """Log one bag into a new recording of ``sinks``: the view of its session, and with
    ``hook`` the model's predictions (attached to the session).

    ``at_s``: the recording opens with the time cursor there, seconds from the bag's first
    message (``viewer.layout.opening_at``), and a viewer that takes time controls is paused
    there once the bag is logged; what did not work is a warning to ``progress``.

    A bag that cannot be read leaves no half-written .rrd behind.

    Raises:
        BagError, StreamError: the bag cannot be read.
        LabelFileError: with ``label_policy="use"``, a label file that cannot be used.
        ModelError: the model does not fit the bag (the view is logged).
    """
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.viewer.bag_view import log_session, open_logged
    from contact_viewer.viewer.layout import layout_sender

    check_path(bag)
    settings = session.session_for(bag, label_policy=label_policy)
    n_saved = len(sinks.saved)
    rec = sinks.open(bag, fingerprint(bag).recording_id, None)
    send_layout = layout_sender(rec, output.blueprint, model=hook is not None)
    try:
        try:
            opened, frames, mel_pass = open_logged(bag, rec, settings,
                                                   raw_images=output.raw_images,
                                                   on_roles=send_layout)
            view = log_session(opened, rec, frames_logged=frames, mel_pass=mel_pass,
                               model=None if hook is None else hook.title)
        except ContactViewerError:
            rec.disconnect()
            if len(sinks.saved) > n_saved and sinks.saved[-1].exists():
                sinks.saved.pop().unlink()  # no half-empty .rrd for a bag that failed
            raise
        if hook is not None:
            from contact_viewer.viewer.predictions import log_model_pass

            log_model_pass(rec, opened, hook)
        if at_s is not None and sinks.viewer_url is None:
            send_layout.send_at(at_s)  # a .rrd or a web viewer: the layout holds the cursor
    finally:
        rec.flush()
    if at_s is not None:
        _go_to(bag, view, sinks, send_layout, at_s, progress or Progress())
    return view


def _go_to(bag: Path, view: BagView, sinks: Sinks, layout: LayoutSender, at_s: float,
           progress: Progress) -> None:
    """Pause a viewer that takes time controls at ``at_s`` (else the layout holds the cursor
    there: ``viewer.layout.opening_at``); warn about what cannot work."""
    from contact_viewer.viewer.cursor import seek_viewer

    duration = view.data.duration_s
    if not 0.0 <= at_s <= duration:
        progress.warn(f"{bag}: --at {at_s:g} s is outside the bag (0 to {duration:.2f} s "
                      "from its first message)")
    if layout.blueprint.endswith(".rbl"):
        progress.warn(f"{bag}: --at with the layout file {layout.blueprint}: the recording "
                      "opens where that layout says")
    url = sinks.viewer_url
    if url is not None:
        problem = seek_viewer(url, layout.rec.get_recording_id(), view.session.timebase, at_s)
        if problem is not None:
            progress.warn(f"{bag}: --at {at_s:g} s: {problem}; the layout holds the cursor "
                          "there instead (space pauses it)")
            if layout.send_at(at_s):
                layout.rec.flush()


def finish_outputs(sinks: Sinks, progress: Progress) -> str | None:
    """Report where the web viewer is served; when serving, keep serving until Ctrl-C /
    SIGTERM. Returns the serving line (or None).

    Callers still ``sinks.close()`` in a ``finally``, so an interrupt at any point (also
    before this) stops a server the command started.
    """
    if sinks.serving is not None:
        progress.note(sinks.serving)
    if sinks.output.mode == "serve":
        progress.note("press Ctrl-C to stop serving")
        sinks.wait_and_close()
    return sinks.serving


def _shown(view: BagView, bag: Path, sinks: Sinks, seconds: float) -> ShownBag:
    from contact_viewer.model.bagpass import BagPredictions

    session = view.session
    predictions = session.predictions
    return ShownBag(
        bag=bag, recording=sinks.saved[-1] if sinks.output.mode == "save" and sinks.saved
        else None, duration_s=view.data.duration_s, frames=view.frames_logged,
        contact_intervals=sum(s.contact for s in session.segments), label=view.analysis.label,
        label_file=session.label_file if session.truth_source == "label_file" else None,
        seconds=seconds,
        predictions=predictions if isinstance(predictions, BagPredictions) else None)


def view_bags(bags: Sequence[Path], settings: ViewCommandSettings | None = None,
              progress: Progress | None = None) -> ViewResult:
    """Open each bag (folders: every bag found in them) in its own recording.

    A bag that fails is reported and listed in ``failures``; the others still open. With
    ``serve`` this returns when serving stops (Ctrl-C).

    Raises:
        ModelError: ``model`` is not a usable model directory (before any bag is read).
        ConfigError: an unknown blueprint (before any bag is read).
        OutputError: ``save`` cannot be written (before any bag is read).
        ViewerError: the viewer or server cannot start.
    """
    from contact_viewer.viewer.layout import check_blueprint

    settings = settings or ViewCommandSettings()
    progress = progress or Progress()
    found, failures = discover(bags, progress)
    result = ViewResult(failures=failures)
    if not found:
        return result
    if settings.output.save is not None:  # before the model and the layout are loaded
        from contact_viewer.viewer.sinks import check_save

        check_save(settings.output.output(), len(found))
    hook = model_hook(settings.model, settings.runtime, progress)
    check_blueprint(settings.output.blueprint)  # a bad name fails before any work
    sinks = open_sinks(settings.output, len(found), progress)
    watching = contextlib.ExitStack()
    if hook is not None:  # a fusion model's encoders report the windows done within a bag
        from contact_viewer.model.encoders import observe_batches

        progress.begin(len(found), "predicting")
        watching.enter_context(observe_batches(progress.windows))
    try:
        for bag in found:
            started = time.perf_counter()
            progress.start(bag.name)
            try:
                view = show_bag(bag, sinks, settings.output, settings.session, hook=hook,
                                at_s=settings.at_s, progress=progress)
            except ContactViewerError as err:
                result.failures.append(progress.fail(bag, err))
                continue
            shown = _shown(view, bag, sinks, time.perf_counter() - started)
            result.shown.append(shown)
            if shown.label_file is not None:
                progress.note(f"{bag}: intervals from {shown.label_file}")
            for w in view.session.warnings:
                progress.warn(w)
            where = f" -> {shown.recording}" if shown.recording is not None else ""
            progress.note(f"{bag}: {shown.duration_s:.1f} s, {shown.frames} frames, "
                          f"{shown.contact_intervals} contact intervals ({shown.label}) in "
                          f"{shown.seconds:.2f} s{where}")
            if shown.predictions is not None:
                p = shown.predictions
                m = p.metrics()
                progress.note(f"{bag}: model: {len(p)} windows, {int(p.errors().sum())} "
                              f"disagree with the intervals ({m.n} labelled, accuracy "
                              f"{m.accuracy:.2f})" + (" [cached]" if p.from_cache else ""))
        result.serving = finish_outputs(sinks, progress)
        result.recordings = list(sinks.saved)
    finally:
        watching.close()
        sinks.close()  # also on Ctrl-C / SIGTERM at any point: never leave the server behind
    return result

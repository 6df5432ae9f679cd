"""Where recordings go: a native viewer, an .rrd file, a local server, or a remote viewer.

The viewer and the server are started through :mod:`contact_viewer.viewer.process`, bound to
127.0.0.1 (``--serve`` binds ``--bind``), before any bag is read: a port in use fails at once.
:class:`Sinks` routes the recordings of ``contact-viewer BAG``; :func:`open_live` routes
``tune``'s one recording; :func:`serve_recording` serves one recording from this process
(``annotate``'s page reads it), its port checked the same way. Each wraps what fails in one
error naming it (``save_to``, ``connect_to``, ``start_viewer``).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import rerun as rr

from blueprints.paths import APP_ID
from contact_viewer.bag.discover import bag_stem
from contact_viewer.errors import OutputError, ViewerError
from contact_viewer.fsio import check_writable
from contact_viewer.viewer.page_release import PageRelease
from contact_viewer.viewer.process import (
    LIVE_VIEWER_ENV,
    LOOPBACK,
    OWN_WINDOW_ARGS,
    ViewerProcess,
    accepts,
    check_port_free,
    connect_client,
    free_port,
    port_error,
)

Mode = Literal["spawn", "save", "serve", "connect"]

#: Seconds :func:`serve_recording` waits for the recording's server to answer a flush.
SERVE_CHECK_S = 5.0


@dataclass(frozen=True)
class Output:
    """Where to send recordings.

    Attributes:
        mode: ``spawn`` a native viewer, ``save`` .rrd files, ``serve`` a local web viewer,
            or ``connect`` to a running viewer at ``url``.
        save_path: the .rrd file (one bag) or folder (several bags) for ``save``.
        url: gRPC URL for ``connect``.
        bind: address servers listen on (``serve``); 127.0.0.1 unless the user asks.
        grpc_port: gRPC port of the viewer ``spawn`` starts (or finds running there) and of
            the ``serve`` server.
        web_port: the web viewer's port for ``serve``.
    """

    mode: Mode = "spawn"
    save_path: Path | None = None
    url: str | None = None
    bind: str = "127.0.0.1"
    grpc_port: int = 9876
    web_port: int = 9090


def has_display() -> bool:
    """Whether a native window can open (always on macOS / Windows; X11 or Wayland on Linux)."""
    if sys.platform in {"darwin", "win32"}:
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rrd_path_for(bag: Path, output: Output, n_bags: int, taken: set[Path] | None = None,
                 tag: str = "") -> Path:
    """The .rrd a bag is saved to: --save FILE for one bag, --save DIR/<bag>.rrd for several.

    Two bags of the same name (``a/x.bag``, ``b/x.bag``) must not overwrite each other: a
    name already ``taken`` gets ``-<tag>`` (a short fingerprint) appended.
    """
    stem = bag_stem(bag)
    if output.save_path is not None and _one_file(output, n_bags):
        return output.save_path
    folder = Path.cwd() if output.save_path is None else output.save_path
    target = folder / f"{stem}.rrd"
    if taken and target in taken:
        target = folder / f"{stem}-{tag}.rrd"
    return target


def serve_recording(rec: rr.RecordingStream, *, port: int | None, memory_limit: str,
                    allow_origin: str, also: Sequence[Any] = ()) -> str:
    """Serve ``rec`` over gRPC on 127.0.0.1 from this process; its URL once it listens.

    The port is checked as a viewer's are (``process.check_port_free``) before Rerun's server
    binds it, and the bind is confirmed after: that server only logs a port it cannot bind
    and then drops every message, but a flush fails once its thread stopped. A port taken in
    between is thus caught: one picked here (``port`` None) is replaced by another free one
    (three tries); one the caller named is a ViewerError naming it.

    Args:
        rec: the recording (its sinks are replaced).
        port: the gRPC port, or None for a free one.
        memory_limit: what the server keeps for viewers that connect later (``"25%"``).
        allow_origin: the web page origin allowed to read it (``http://127.0.0.1:PORT``).
        also: more sinks the recording goes to (a ``rr.FileSink``: a copy on disk).

    Raises:
        ViewerError: the port is in use or cannot be bound, named.
    """
    for attempt in range(3):
        chosen = free_port(LOOPBACK) if port is None else port
        try:
            check_port_free(LOOPBACK, chosen, "gRPC")
            rec.set_sinks(rr.GrpcServerSink(bind_ip=LOOPBACK, port=chosen,
                                            server_memory_limit=memory_limit,
                                            cors_allow_origin=[allow_origin]), *also)
            confirm_served(rec, chosen)
        except ViewerError:
            if port is not None or attempt == 2:
                raise
            continue
        return f"rerun+http://{LOOPBACK}:{chosen}/proxy"
    raise AssertionError("unreachable")


def confirm_served(rec: rr.RecordingStream, port: int) -> None:
    """Raise ViewerError naming ``port`` unless ``rec``'s gRPC server sink is listening (its
    flush answers; once the server failed to bind, every flush fails at once)."""
    try:
        rec.flush(timeout_sec=SERVE_CHECK_S)
    except RuntimeError as err:  # "gRPC server thread shut down"
        raise port_error(LOOPBACK, port, "gRPC") from err


def _one_file(output: Output, n_bags: int) -> bool:
    """Whether ``save`` writes the one file ``save_path`` names (else a folder of .rrd)."""
    return n_bags == 1 and output.save_path is not None and output.save_path.suffix == ".rrd"


def save_to(rec: rr.RecordingStream, target: Path, blueprint: Any = None) -> PageRelease:
    """Stream ``rec`` to the .rrd ``target`` (its folder made); returns what keeps the file
    out of the page cache as it grows (``viewer.page_release``: close it once ``rec`` is
    flushed).

    Raises:
        OutputError: ``target`` cannot be written, named.
    """
    check_writable(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        rec.save(target, default_blueprint=blueprint)
    except (RuntimeError, OSError) as err:
        raise OutputError(f"cannot be written: {err}", path=target) from err
    return PageRelease(target)


def connect_to(rec: rr.RecordingStream, url: str, mode: str, blueprint: Any = None, *,
               path: Path | None = None) -> None:
    """Send ``rec`` to the viewer or server at the gRPC ``url``.

    Raises:
        ViewerError: it cannot be opened (``mode`` and ``path`` name what for).
    """
    try:
        rec.connect_grpc(url, default_blueprint=blueprint)
    except (RuntimeError, OSError) as err:
        raise ViewerError(f"cannot open the {mode} output: {err}", path=path) from err


def start_viewer(viewer: ViewerProcess, *, connect: bool = True) -> ViewerProcess:
    """Start ``viewer`` (its ports checked first, ``ViewerProcess.start``).

    Raises:
        ViewerError: it cannot start: ``cannot start the viewer: `` and why (a port in use
            is named).
    """
    try:
        return viewer.start(connect=connect)
    except ViewerError as err:
        raise ViewerError(f"cannot start the viewer: {err}") from err


@dataclass
class LiveOutput:
    """Where a live recording (``tune``'s, re-laid out after every change) went.

    Attributes:
        viewer: the viewer started here, or None (``save``, ``connect``, or none could start).
        client: a ``rerun.experimental.ViewerClient`` of the viewer showing it (for its time
            cursor), or None.
        shown: whether the recording is shown or saved (one nothing shows takes no layout).
        notes: where it went, for the user.
        warnings: what failed without stopping the command (a headless viewer that could not
            start: the recording then goes nowhere).
        url: the gRPC address of the viewer it was sent to, or None (``save``, none).
    """

    viewer: ViewerProcess | None = None
    client: Any = None
    shown: bool = True
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    url: str | None = None


def companion_stream(rec: rr.RecordingStream, url: str) -> rr.RecordingStream:
    """A second stream of ``rec``'s recording (same application and recording id) with a
    connection of its own to the viewer at ``url``: what it logs shows in the same
    recording, and ``rec``'s flushes do not wait for it (``tune``'s camera frames, logged
    while its lanes are: a lane's flush waited behind up to 128 MiB of frames).

    Raises:
        ViewerError: it cannot connect.
    """
    application = rr.get_application_id(recording=rec) or APP_ID
    companion = rr.RecordingStream(application, recording_id=rec.get_recording_id())
    companion.set_log_time_enabled(False)
    connect_to(companion, url, "viewer")
    return companion


def live_viewer(*, headless: bool, bind: str = LOOPBACK, port: int | None = None
                ) -> ViewerProcess:
    """The viewer :func:`open_live` starts (not started yet): the chunk store's compactor off
    (``LIVE_VIEWER_ENV``); a window of its own keeps no server history (``OWN_WINDOW_ARGS``),
    while a headless one keeps Rerun's default for the viewer the user connects to it later;
    left running when closed unless headless."""
    return ViewerProcess(() if headless else OWN_WINDOW_ARGS, headless=headless, bind=bind,
                         port=port, detach=not headless, env=LIVE_VIEWER_ENV)


def open_live(rec: rr.RecordingStream, *, save: Path | None = None, connect: str | None = None,
              headless: bool = False, bind: str = LOOPBACK, port: int | None = None
              ) -> LiveOutput:
    """Point ``rec`` at the .rrd ``save``, the running viewer at ``connect``, or a viewer
    started here on ``bind:port`` (None: a free port; headless when asked or when there is
    no display, left running for the user otherwise). A headless viewer that cannot start
    is a warning: nothing shows the recording, so it gets no sink at all (what is logged is
    dropped, not kept in memory generation after generation).

    Raises:
        OutputError: ``save`` cannot be written.
        ViewerError: the viewer at ``connect`` does not answer, or a native viewer cannot
            start (a port in use is named).
    """
    if save is not None:
        save_to(rec, save).close()  # ``tune``'s .rrd: its pages left cached
        return LiveOutput(notes=[f"no viewer: recording to {save}; the time cursor is the "
                                 "last goto"])
    if connect:
        client = connect_client(connect, timeout_s=15.0)
        connect_to(rec, connect, "connect")
        return LiveOutput(client=client, notes=[f"viewer at {connect}"], url=connect)
    out = LiveOutput()
    without_display = not headless and not has_display()
    if without_display:
        out.notes.append("no display (DISPLAY and WAYLAND_DISPLAY are unset): starting the "
                         "viewer headless; connect to it with `rerun --connect URL` to look")
    headless = headless or without_display
    viewer = live_viewer(headless=headless, bind=bind, port=port)
    if not headless:
        out.viewer = start_viewer(viewer)
    else:
        try:
            out.viewer = viewer.start()
        except ViewerError as err:
            out.warnings.append(f"{err}; tuning without a viewer (the time cursor is the last "
                                "goto)")
            rec.set_sinks()
            out.shown = False
            return out
    try:
        connect_to(rec, out.viewer.url, "viewer")
    except BaseException:
        out.viewer.close()
        raise
    out.client = out.viewer.client
    out.url = out.viewer.url
    kind = "headless viewer" if headless else "viewer"
    out.notes.append(f"{kind} at {out.viewer.url} (pid {out.viewer.pid})")
    return out


def close_live(rec: rr.RecordingStream, viewer: ViewerProcess | None) -> None:
    """Flush and disconnect ``rec``; end ``viewer`` (when one was started)."""
    with contextlib.suppress(Exception):
        rec.flush(timeout_sec=5.0)
    rec.disconnect()
    if viewer is not None:
        viewer.close()


def check_save(output: Output, n_bags: int) -> None:
    """OutputError naming the file or folder ``save`` writes (``save_path``, else the current
    folder) when it cannot be written; nothing for the other modes."""
    if output.mode == "save":
        check_writable(output.save_path or Path.cwd(), folder=not _one_file(output, n_bags))


class Sinks:
    """Creates one recording per bag and wires it to the chosen output.

    ``serve`` starts the viewer's gRPC server and web viewer (bound to ``output.bind``) here,
    before any bag is read; ``spawn`` starts one native viewer on 127.0.0.1 port
    ``output.grpc_port``, or uses the viewer already listening there, as ``rr.spawn()`` does.
    Every recording connects to it. Call :meth:`close` in a ``finally``: it stops the server
    (a native viewer window stays open, detached). ``spawn`` without a display saves .rrd
    files in ``headless_dir`` instead (default: the current folder), replacing earlier ones:
    the user named none of them. ``save`` checks its file or folder here, before any bag.

    Raises:
        ViewerError: the server or viewer could not start (a port in use is named).
        OutputError: the .rrd file or folder cannot be written.
    """

    def __init__(self, output: Output, n_bags: int, headless_dir: Path | None = None) -> None:
        self.output = output
        self.n_bags = n_bags
        self.saved: list[Path] = []
        self.notes: list[str] = []
        #: The line telling where the web viewer is (``serve``), else None.
        self.serving: str | None = None
        self.viewer: ViewerProcess | None = None
        self._url: str | None = None
        self._pages: list[PageRelease] = []  # of the .rrd files being saved
        if output.mode == "spawn" and not has_display():
            self.output = Output(mode="save", save_path=headless_dir)
            where = Path.cwd() if headless_dir is None else headless_dir
            self.notes.append("no display found (DISPLAY and WAYLAND_DISPLAY are unset): "
                              f"saving .rrd files in {where} instead of opening a viewer")
        elif output.mode == "spawn":
            self._spawn()
        elif output.mode == "serve":
            self._serve()
        check_save(self.output, n_bags)  # before any bag is read

    def open(self, bag: Path, recording_id: str, blueprint: rr.blueprint.Blueprint | None
             ) -> rr.RecordingStream:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        rec.send_recording_name(bag.name)
        mode = self.output.mode
        if mode == "save":
            target = rrd_path_for(bag, self.output, self.n_bags, set(self.saved),
                                  recording_id[:8])
            self._release_pages()  # the bag before was flushed
            self._pages.append(save_to(rec, target, blueprint))
            self.saved.append(target)
        elif mode in ("spawn", "serve"):
            connect_to(rec, self._url or "", mode, blueprint, path=bag)
        elif mode == "connect":
            connect_to(rec, self.output.url or "", mode, blueprint, path=bag)
        rec.set_log_time_enabled(False)
        return rec

    @property
    def viewer_url(self) -> str | None:
        """The gRPC URL of the viewer the recordings go to, when it is one that takes time
        controls (``spawn``, ``connect``); None when saving or serving a web viewer."""
        if self.output.mode == "spawn":
            return self._url
        if self.output.mode == "connect":
            return self.output.url
        return None

    def _spawn(self) -> None:
        """Start the native viewer, detached, listening on 127.0.0.1 only."""
        port = self.output.grpc_port
        if accepts(LOOPBACK, port):
            self._url = f"rerun+http://{LOOPBACK}:{port}/proxy"
            self.notes.append(f"a viewer is already listening on {LOOPBACK}:{port}: sending the "
                              "recordings to it")
            return
        # What rr.spawn() passes, but bound to loopback (its viewer listens on 0.0.0.0).
        viewer = ViewerProcess(["--memory-limit", "75%", "--expect-data-soon", *OWN_WINDOW_ARGS],
                               bind=LOOPBACK, port=port, detach=True)
        self.viewer = start_viewer(viewer, connect=False)
        self._url = viewer.url

    def _serve(self) -> None:
        """Start the viewer's own gRPC + web server, bound to ``output.bind``.

        The SDK's web server binds every interface with no option to change it, so the
        ``rerun`` binary serves instead: ``--bind`` covers both of its ports. Both ports are
        checked before it starts and waited for after; "serving" is said only once both
        accept while the server runs.
        """
        out = self.output
        server = ViewerProcess(["--serve-web"], bind=out.bind, port=out.grpc_port,
                               web_port=out.web_port, detach=False, timeout_s=15.0)
        try:
            server.start(connect=False)
        except ViewerError as err:
            raise ViewerError(f"cannot serve: {err}; choose free ports with --port (gRPC) and "
                              "--web-port (web viewer)") from err
        self.viewer = server
        self._url = server.url
        self.serving = (f"serving {server.url}; open "
                        f"http://{server.host}:{out.web_port}/?url={server.url}")

    def wait_and_close(self) -> None:
        """Keep serving until Ctrl-C (or SIGTERM), then stop the server."""
        try:
            if self.viewer is not None:
                self.viewer.wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def _release_pages(self) -> None:
        for pages in self._pages:
            pages.close()
        self._pages.clear()

    def close(self) -> None:
        """Stop the server this started; a native viewer (detached) stays open. The last
        .rrd saved is released from the page cache."""
        self._release_pages()
        if self.viewer is not None:
            self.viewer.close()

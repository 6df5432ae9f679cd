"""Where recordings go: a native viewer, an .rrd file, a local server, or a remote viewer."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import rerun as rr

from contact_viewer.errors import ViewerError
from contact_viewer.viewer.paths import APP_ID

Mode = Literal["spawn", "save", "serve", "connect"]


@dataclass(frozen=True)
class Output:
    """Where to send recordings.

    Attributes:
        mode: ``spawn`` a native viewer, ``save`` .rrd files, ``serve`` a local web viewer,
            or ``connect`` to a running viewer at ``url``.
        save_path: the .rrd file (one bag) or folder (several bags) for ``save``.
        url: gRPC URL for ``connect``.
        bind: address servers listen on (``serve``); 127.0.0.1 unless the user asks.
        grpc_port, web_port: ports for ``serve``.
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
    stem = bag.name.removesuffix(".bag").removesuffix(".mcap").removesuffix(".db3")
    if n_bags == 1 and output.save_path is not None and output.save_path.suffix == ".rrd":
        return output.save_path
    folder = Path.cwd() if output.save_path is None else output.save_path
    target = folder / f"{stem}.rrd"
    if taken and target in taken:
        target = folder / f"{stem}-{tag}.rrd"
    return target


class Sinks:
    """Creates one recording per bag and wires it to the chosen output.

    The first recording of ``serve`` starts the gRPC server (bound to ``output.bind``) and
    the web viewer; later recordings connect to it. ``spawn`` starts one native viewer.
    """

    def __init__(self, output: Output, n_bags: int) -> None:
        self.output = output
        self.n_bags = n_bags
        self._server_process: subprocess.Popen[bytes] | None = None
        self.saved: list[Path] = []
        self.notes: list[str] = []
        if output.mode == "spawn" and not has_display():
            self.output = Output(mode="save", save_path=output.save_path)
            self.notes.append("no display found (DISPLAY and WAYLAND_DISPLAY are unset): "
                              "saving .rrd files instead of opening a viewer")

    def open(self, bag: Path, recording_id: str, blueprint: rr.blueprint.Blueprint | None
             ) -> rr.RecordingStream:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        rec.send_recording_name(bag.name)
        mode = self.output.mode
        try:
            if mode == "save":
                target = rrd_path_for(bag, self.output, self.n_bags, set(self.saved),
                                      recording_id[:8])
                target.parent.mkdir(parents=True, exist_ok=True)
                rec.save(target, default_blueprint=blueprint)
                self.saved.append(target)
            elif mode == "spawn":
                rec.spawn(default_blueprint=blueprint)
            elif mode == "connect":
                rec.connect_grpc(self.output.url, default_blueprint=blueprint)
            elif mode == "serve":
                rec.connect_grpc(self._serve(bag), default_blueprint=blueprint)
        except (RuntimeError, OSError) as err:
            raise ViewerError(f"cannot open the {mode} output: {err}", path=bag) from err
        rec.set_log_time_enabled(False)
        return rec

    def _serve(self, bag: Path) -> str:
        """Start (once) the viewer's own gRPC + web server, bound to ``output.bind``.

        The SDK's web server binds every interface with no option to change it, so the
        ``rerun`` binary serves instead: ``--bind`` covers both of its ports.
        """
        out = self.output
        url = f"rerun+http://{out.bind}:{out.grpc_port}/proxy"
        if self._server_process is not None:
            return url
        from contact_viewer.viewer.screenshot import rerun_binary

        cmd = [str(rerun_binary()), "--serve-web", "--bind", out.bind, "--port",
               str(out.grpc_port), "--web-viewer-port", str(out.web_port)]
        self._server_process = subprocess.Popen(cmd, stdout=subprocess.DEVNULL,
                                                stderr=subprocess.PIPE, start_new_session=True)
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline:
            if self._server_process.poll() is not None:
                err = self._server_process.stderr.read().decode(errors="replace")[-500:] \
                    if self._server_process.stderr else ""
                raise ViewerError(f"the web viewer server exited: {err.strip()}", path=bag)
            with contextlib.suppress(OSError), socket.create_connection(
                    (out.bind, out.grpc_port), timeout=0.2):
                break
            time.sleep(0.1)
        self.notes.append(f"serving {url}; open http://{out.bind}:{out.web_port}/?url={url}")
        return url

    def wait_and_close(self) -> None:
        """Keep serving until Ctrl-C (or SIGTERM), then stop the server."""
        try:
            if self._server_process is not None:
                self._server_process.wait()
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self) -> None:
        if self._server_process is not None and self._server_process.poll() is None:
            self._server_process.terminate()
            try:
                self._server_process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._server_process.kill()

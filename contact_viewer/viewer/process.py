"""The ``rerun`` binary as a child process: the one place that starts, waits for and stops it.

Every viewer or server contact-viewer starts is a :class:`ViewerProcess`: the native viewer of
``contact-viewer BAG`` (``rr.spawn()`` is not used: its viewer listens on 0.0.0.0), the web
viewer and gRPC server of ``--serve``, the viewer of ``tune`` (native or headless), and the
tests' headless harness. A :class:`ViewerProcess`

* checks that its ports are free on its bind address before it starts (a port in use is a
  :class:`~contact_viewer.errors.ViewerError` naming it, not a server that never serves);
* starts the real viewer binary (not the ``rerun`` wrapper script, whose death can leave the
  viewer running) in its own process group, ``--bind 127.0.0.1`` unless told otherwise;
* waits until every port it serves accepts connections while the process still runs, and
  optionally connects a :class:`rerun.experimental.ViewerClient`;
* stops its whole process group on :meth:`~ViewerProcess.close`, and at interpreter exit if
  still running, unless it is *detached* (a native viewer window the user keeps looking at);
  after a stop signal, the watchdog of ``contact_viewer.stopping`` kills the group if the
  command has not stopped by its deadline.

Times are seconds.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import errno
import os
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING

from contact_viewer import stopping
from contact_viewer.errors import ViewerError

if TYPE_CHECKING:
    from rerun.experimental import ViewerClient

#: The address every viewer and server contact-viewer starts listens on unless told otherwise.
LOOPBACK = "127.0.0.1"

#: Log filter for the viewer: warnings and errors, except the two "software rasterizer" warnings
#: lavapipe always triggers; every viewer log line is also shown as a toast over the views.
VIEWER_RUST_LOG = "warn,re_renderer::context=error,egui_wgpu=error"

#: The environment of a viewer that a whole take streams into (``tune``'s): its chunk store's
#: compactor off (``RERUN_CHUNK_MAX_BYTES=0``). The recording arrives in ``send_columns``
#: blocks (60 JPEG frames; thousands of samples), already chunks the viewer can query; with
#: the compactor on, the headless viewer of ``tune`` on a 30-min JPEG bag (a 2.3 GB
#: recording) peaked at 7.6 GB of RSS, with it off 5.0 GB, every frame still shown. Nothing
#: is dropped, unlike ``--memory-limit``, which drops the take's oldest rows once reached (at
#: 3 GB, the frames of the first 15 minutes and more were gone).
LIVE_VIEWER_ENV: Mapping[str, str] = {"RERUN_CHUNK_MAX_BYTES": "0"}

#: Arguments for a viewer whose own window is the only one that shows what it receives: its
#: gRPC server keeps no history for viewers that connect later (``--server-memory-limit 0B``).
#: The viewer's window takes the data from its server in-process, and the server also keeps
#: a copy, up to 1 GiB by default, only for a second viewer connecting later
#: (rerun-io/rerun#10298): a headless viewer sent 979 MB of JPEG frames held 2409 MB with it,
#: 1412 MB without. Not for a headless viewer, which nobody sees unless they connect later.
OWN_WINDOW_ARGS: tuple[str, ...] = ("--server-memory-limit", "0B")

_POLL_S = 0.1
_STOP_GRACE_S = 5.0
_VULKAN_ICD_DIRS = (
    Path("/usr/share/vulkan/icd.d"),
    Path("/etc/vulkan/icd.d"),
    Path("/usr/local/share/vulkan/icd.d"),
)


def rerun_binary() -> Path:
    """The real viewer executable that the venv's ``rerun`` wrapper script runs.

    The ``rerun`` on PATH is a Python script that runs this binary as a child process, so
    signalling the script can leave the viewer running. ``RERUN_CLI_PATH`` overrides it, as it
    does for the wrapper.
    """
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return Path(override)
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.is_file():
        raise ViewerError("the rerun-sdk wheel has no viewer binary", path=binary)
    return binary


def vulkan_missing() -> str | None:
    """Why a headless viewer cannot render here (no Vulkan loader or driver), or None if it can."""
    try:
        ctypes.CDLL("libvulkan.so.1")
    except OSError:
        return "no Vulkan loader (libvulkan.so.1); install Debian libvulkan1 mesa-vulkan-drivers"
    icd_env = os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES")
    if icd_env:
        return None
    if any(any(d.glob("*.json")) for d in _VULKAN_ICD_DIRS if d.is_dir()):
        return None
    return "no Vulkan driver (ICD) installed; install Debian mesa-vulkan-drivers"


def free_port(host: str = LOOPBACK) -> int:
    """A TCP port on ``host`` that is free right now."""
    with socket.socket(_family(host), socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        port: int = sock.getsockname()[1]
        return port


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def connect_host(bind: str) -> str:
    """The address a client on this machine reaches a server bound to ``bind`` at."""
    return LOOPBACK if bind in ("0.0.0.0", "::", "") else bind


def check_port_free(host: str, port: int, what: str) -> None:
    """Raise ViewerError unless a server could listen on ``host:port`` right now.

    It binds the port as the viewer will (``SO_REUSEADDR``: a port in TIME_WAIT is free, one
    another program listens on is not) and lets go at once.

    Args:
        host: the bind address.
        port: the TCP port.
        what: what the port is for, for the message (``"gRPC"``, ``"web viewer"``).
    """
    with socket.socket(_family(host), socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as err:
            raise port_error(host, port, what, err) from err


def port_error(host: str, port: int, what: str, err: OSError | None = None) -> ViewerError:
    """The one message for a port that cannot be listened on: in use (``err`` EADDRINUSE, or
    no ``err``: a server found it taken), or the OS's reason."""
    if err is None or err.errno == errno.EADDRINUSE:
        return ViewerError(f"port {port} ({what}) on {host} is already in use by another "
                           "program")
    return ViewerError(f"cannot listen on {host} port {port} ({what}): {err.strerror or err}")


def accepts(host: str, port: int, timeout_s: float = 0.2) -> bool:
    """Whether something accepts TCP connections on ``host:port`` now."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def connect_client(url: str, *, timeout_s: float = 30.0,
                   proc: subprocess.Popen[bytes] | None = None) -> ViewerClient:
    """A ``rerun.experimental.ViewerClient`` connected to ``url`` once it answers ``get_state``.

    Raises:
        ViewerError: no answer in ``timeout_s`` seconds, or ``proc`` exited.
    """
    from rerun.experimental import ViewerClient

    deadline = time.monotonic() + timeout_s
    last = ""
    while True:
        if proc is not None and proc.poll() is not None:
            raise ViewerError(f"the viewer exited with status {proc.returncode}")
        try:
            client = ViewerClient.connect(url)
            client.get_state()
            return client
        except Exception as err:  # not up yet
            last = str(err)
        if time.monotonic() >= deadline:
            break
        time.sleep(_POLL_S)
    raise ViewerError(f"no answer from the viewer at {url} in {timeout_s:.0f} s ({last})")


#: Processes to stop at interpreter exit if nobody closed them (not the detached ones); held
#: here until closed, so one whose owner was dropped (an interrupted start) is stopped too.
_RUNNING: set[ViewerProcess] = set()


@atexit.register
def _stop_leftovers() -> None:
    for viewer in list(_RUNNING):
        viewer.close()


def _kill_leftovers() -> None:
    """The stop watchdog's last step (``contact_viewer.stopping``): SIGKILL the process group
    of every viewer still running that is not detached, without waiting."""
    for viewer in list(_RUNNING):
        proc = viewer._proc
        if proc is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)


stopping.add_deadline_hook(_kill_leftovers)


class ViewerProcess:
    """The ``rerun`` binary listening on ``bind:port`` (gRPC), and ``web_port`` when given.

    Args:
        args: further command-line arguments (``--serve-web``, ``--window-size``, files to
            open, ...).
        headless: run ``--headless`` (no window; software Vulkan is enough) with a private
            runtime folder.
        bind: address its servers listen on; 127.0.0.1 unless the user asks.
        port: gRPC port; None picks a free one (and retries on a port race).
        web_port: the web viewer's port, for ``--serve-web``; checked and waited for too.
        detach: leave the process running when closed and when Python exits (a native viewer
            window the user looks at); ``close(force=True)`` still stops it.
        env: environment variables to set for it, over this process's.
        log_path: file for its stdout and stderr (default: a temporary one).
        timeout_s: how long :meth:`start` waits for the ports and the client, in seconds.
    """

    def __init__(self, args: Sequence[str] = (), *, headless: bool = False, bind: str = LOOPBACK,
                 port: int | None = None, web_port: int | None = None,
                 detach: bool = False, env: Mapping[str, str] | None = None,
                 log_path: Path | None = None, timeout_s: float = 30.0) -> None:
        self.args = [str(a) for a in args]
        self.headless = headless
        self.bind = bind
        self.auto_port = port is None
        self.port = port if port is not None else free_port(bind)
        self.web_port = web_port
        self.detach = detach
        self.env = dict(env or {})
        self.log_path = log_path
        self.timeout_s = timeout_s
        self.client: ViewerClient | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None
        self._tmp: tempfile.TemporaryDirectory[str] | None = None

    # -- where it is ------------------------------------------------------------------------

    @property
    def host(self) -> str:
        """The address to reach it at from this machine."""
        return connect_host(self.bind)

    @property
    def url(self) -> str:
        """The gRPC URL a recording and a ``ViewerClient`` connect to."""
        return f"rerun+http://{self.host}:{self.port}/proxy"

    @property
    def pid(self) -> int | None:
        """Process id of the viewer binary (also its process group id) once started."""
        return self._proc.pid if self._proc is not None else None

    @property
    def ports(self) -> dict[str, int]:
        """What each port is for -> the port."""
        ports = {"gRPC": self.port}
        if self.web_port is not None:
            ports["web viewer"] = self.web_port
        return ports

    def alive(self) -> bool:
        """Whether the process runs."""
        return self._proc is not None and self._proc.poll() is None

    def command(self) -> list[str]:
        """The command line it runs (or ran)."""
        cmd = [str(rerun_binary())]
        if self.headless:
            # Vulkan only: the default also probes OpenGL through EGL, which needs more libraries.
            cmd += ["--headless", "--renderer", "vulkan", "--hide-welcome-screen"]
        cmd += ["--bind", self.bind, "--port", str(self.port)]
        if self.web_port is not None:
            cmd += ["--web-viewer-port", str(self.web_port)]
        return cmd + self.args

    def log_tail(self, max_chars: int = 2000) -> str:
        """The end of its stdout and stderr, for error messages."""
        if self._log is None:
            return ""
        self._log.flush()
        with Path(self._log.name).open("rb") as f:
            text = f.read().decode("utf-8", "replace")
        return text[-max_chars:]

    # -- lifecycle --------------------------------------------------------------------------

    def start(self, *, connect: bool = True) -> ViewerProcess:
        """Start it, wait until its ports accept, and connect a client (``connect``).

        Raises:
            ViewerError: a port is in use or cannot be bound, the process exited (the end of
                its log is in the message), or it did not answer in ``timeout_s`` seconds.
                Nothing is left running.
        """
        if self.headless:
            missing = vulkan_missing()
            if missing:
                raise ViewerError(f"cannot start a headless viewer: {missing}")
        if self.web_port is not None and self.web_port == self.port:
            raise ViewerError(f"the gRPC and web viewer ports are both {self.port}")
        deadline = time.monotonic() + self.timeout_s
        for attempt in range(3):
            try:
                self._start_once(deadline, connect)
                return self
            except ViewerError:
                exited = self._proc is not None and self._proc.poll() is not None
                self.close(force=True)
                # A port picked here may be taken by someone else before the viewer binds it.
                if not (self.auto_port and exited and attempt < 2
                        and time.monotonic() < deadline):
                    raise
                self.port = free_port(self.bind)
            except BaseException:  # Ctrl-C or SIGTERM while it starts: nothing left running
                self.close(force=True)
                raise
        raise AssertionError("unreachable")

    def _start_once(self, deadline: float, connect: bool) -> None:
        for what, port in self.ports.items():
            check_port_free(self.bind, port, what)
        env = {**os.environ, **self.env}
        env.setdefault("RUST_LOG", VIEWER_RUST_LOG)
        env.setdefault("RERUN_APP_ONLY", "true")  # no analytics prompt, as rr.spawn() does
        self._tmp = tempfile.TemporaryDirectory(prefix="contact-viewer-rerun-")
        if self.headless and "XDG_RUNTIME_DIR" not in self.env:
            runtime = Path(self._tmp.name) / "xdg-runtime"
            runtime.mkdir(mode=0o700)
            env["XDG_RUNTIME_DIR"] = str(runtime)
        self._log = (self.log_path or Path(self._tmp.name) / "viewer.log").open("wb")
        # Its own session and process group: close() signals the group, so nothing it starts
        # outlives it, and Ctrl-C in the terminal does not reach a detached viewer.
        with stopping.deferred():  # a stop now would leave a process no close() knows of
            self._proc = subprocess.Popen(self.command(), stdin=subprocess.DEVNULL,
                                          stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                          start_new_session=True)
            if not self.detach:
                _RUNNING.add(self)
        waiting = dict(self.ports)
        while waiting:
            if self._proc.poll() is not None:
                raise ViewerError(f"the viewer exited with status {self._proc.returncode} before "
                                  f"it listened on {self.host} port "
                                  f"{', '.join(map(str, waiting.values()))}: "
                                  f"{_last_lines(self.log_tail())}")
            waiting = {w: p for w, p in waiting.items() if not accepts(self.host, p)}
            if not waiting:
                break
            if time.monotonic() >= deadline:
                raise ViewerError(f"the viewer did not listen on {self.host} port "
                                  f"{', '.join(map(str, waiting.values()))} in "
                                  f"{self.timeout_s:.0f} s: {_last_lines(self.log_tail())}")
            time.sleep(_POLL_S)
        if connect:
            self.client = connect_client(self.url, proc=self._proc,
                                         timeout_s=max(0.0, deadline - time.monotonic()))
        elif self._proc.poll() is not None:
            raise ViewerError(f"the viewer exited with status {self._proc.returncode}: "
                              f"{_last_lines(self.log_tail())}")

    def wait(self) -> int | None:
        """Block until the process exits; its exit status (None if it never started)."""
        return self._proc.wait() if self._proc is not None else None

    def close(self, *, force: bool = False) -> None:
        """Stop its process group, unless it is detached (``force`` stops that too).

        SIGTERM, then SIGKILL after 5 s; safe to call twice and from any ``finally``.
        """
        self.client = None
        proc = self._proc
        if proc is not None and (force or not self.detach):
            _stop_group(proc)  # still in _RUNNING: the stop watchdog kills it if this hangs
        self._proc = None
        _RUNNING.discard(self)
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._tmp is not None:
            # A detached viewer keeps writing to its (now unlinked) log; that is harmless.
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> ViewerProcess:
        return self.start() if self._proc is None else self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    for sig in (signal.SIGTERM, signal.SIGKILL):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=_STOP_GRACE_S)
            break
        except subprocess.TimeoutExpired:
            continue
    # The group may hold children even after the leader exited.
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)


def _last_lines(log: str, n: int = 3) -> str:
    """The last ``n`` non-empty lines of a viewer log, without colour codes, on one line."""
    import re

    plain = re.sub(r"\x1b\[[0-9;]*m", "", log)
    lines = [line.strip() for line in plain.splitlines() if line.strip()]
    return " | ".join(lines[-n:]) or "(it printed nothing)"

"""Screenshots of a recording in the real Rerun viewer, run headless.

This is the harness the tests use to prove that a recording actually renders, and the
library side of a future ``contact-viewer screenshot`` command:

* :class:`HeadlessViewer` starts the native viewer with ``--headless`` on a free loopback port,
  drives it through :class:`rerun.experimental.ViewerClient`, and always ends the viewer's own
  process (its whole process group) on exit.
* :func:`screenshot_recording` opens one ``.rrd`` (optionally with an ``.rbl`` blueprint), waits
  until the viewer reports the recording fully loaded, pauses the time cursor at a known time and
  writes a PNG.
* :func:`looks_rendered` tells a screenshot with data in its views from a blank viewer, the
  welcome screen or a catalog table (see :data:`THRESHOLDS` for the calibration).

The viewer needs a Vulkan driver; without a GPU, Mesa's software one (Debian
``mesa-vulkan-drivers``, "lavapipe") works. :func:`vulkan_missing` says why one is missing.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from PIL import Image

from contact_viewer.errors import ViewerError

#: Log filter for the viewer: warnings and errors, except the two "software rasterizer" warnings
#: lavapipe always triggers; every viewer log line is also shown as a toast over the views.
VIEWER_RUST_LOG = "warn,re_renderer::context=error,egui_wgpu=error"

_POLL_S = 0.1
_VULKAN_ICD_DIRS = (
    Path("/usr/share/vulkan/icd.d"),
    Path("/etc/vulkan/icd.d"),
    Path("/usr/local/share/vulkan/icd.d"),
)


def rerun_binary() -> Path:
    """Return the real viewer executable that the venv's ``rerun`` wrapper script runs.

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
    """Return why the viewer cannot render here (no Vulkan loader or driver), or None if it can."""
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


def free_port() -> int:
    """Return a TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@dataclass
class LoadedRecording:
    """What the viewer reported once a recording had fully arrived."""

    store_id: str
    #: Timeline name -> (type, first time, last time); times in ns or ticks.
    timelines: dict[str, tuple[str, int | None, int | None]]
    #: ``(view class, name)`` of every view in the blueprint in use.
    views: list[tuple[str, str]]
    #: ``"view name: severity: summary"`` for every view that reported a problem.
    view_reports: list[str] = field(default_factory=list)


class HeadlessViewer:
    """The native Rerun viewer, headless on a free loopback port, as a context manager.

    ``paths`` (``.rrd`` and ``.rbl`` files) are passed on the viewer's command line: a blueprint
    given this way applies to the recording even though the viewer registers the file under a
    catalog dataset id rather than its application id (opening it later through
    ``ViewerClient.open`` does not). Leaving the ``with`` block ends the viewer's process group.
    """

    def __init__(
        self,
        paths: Sequence[Path] = (),
        *,
        size: tuple[int, int] = (1600, 1000),
        timeout_s: float = 60.0,
        log_file: Path | None = None,
    ) -> None:
        """Prepare (not start) a viewer for ``paths`` with a window of ``size`` (width, height)."""
        self.paths = [Path(p) for p in paths]
        self.size = size
        self.timeout_s = timeout_s
        self.log_file = log_file
        self.port: int | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._client: Any = None
        self._log: IO[bytes] | None = None
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._deadline = 0.0

    # -- lifecycle ------------------------------------------------------------------------

    def __enter__(self) -> HeadlessViewer:
        """Start the viewer and connect to it."""
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """End the viewer, whatever happened."""
        self.close()

    def start(self) -> None:
        """Start the viewer and wait until its control API answers (a few retries on port races)."""
        for path in self.paths:
            if not path.is_file():
                raise ViewerError("no such file to open in the viewer", path=path)
        missing = vulkan_missing()
        if missing:
            raise ViewerError(f"cannot start a headless viewer: {missing}")
        self._deadline = time.monotonic() + self.timeout_s
        self._tmp = tempfile.TemporaryDirectory(prefix="contact-viewer-headless-")
        last_error = ""
        for _attempt in range(3):
            self._spawn()
            try:
                self._connect()
                return
            except ViewerError as err:
                last_error = str(err)
                exited = self._proc is not None and self._proc.poll() is not None
                self._stop_process()
                if not exited or time.monotonic() >= self._deadline:
                    break
        self.close()
        raise ViewerError(f"headless viewer did not start: {last_error}")

    def close(self) -> None:
        """End the viewer's process group and release the log file and temporary folder."""
        self._client = None
        self._stop_process()
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    @property
    def client(self) -> Any:
        """The connected ``rerun.experimental.ViewerClient``."""
        if self._client is None:
            raise ViewerError("the headless viewer is not running")
        return self._client

    @property
    def pid(self) -> int | None:
        """Process id of the viewer binary (also its process group id), while it runs."""
        return self._proc.pid if self._proc is not None else None

    def log_tail(self, max_chars: int = 2000) -> str:
        """Return the end of the viewer's stdout/stderr, for error messages."""
        if self._log is None:
            return ""
        self._log.flush()
        with Path(self._log.name).open("rb") as f:
            text = f.read().decode("utf-8", "replace")
        return text[-max_chars:]

    def _spawn(self) -> None:
        assert self._tmp is not None
        tmp = Path(self._tmp.name)
        self.port = free_port()
        width, height = self.size
        env = dict(os.environ)
        env.setdefault("RUST_LOG", VIEWER_RUST_LOG)
        runtime = tmp / "xdg-runtime"
        runtime.mkdir(mode=0o700, exist_ok=True)
        env.setdefault("XDG_RUNTIME_DIR", str(runtime))
        # A private config/data home keeps a user's viewer settings (UI zoom, persisted
        # blueprints, analytics prompts) out of the screenshots.
        env["XDG_CONFIG_HOME"] = str(tmp / "config")
        env["XDG_DATA_HOME"] = str(tmp / "data")
        cmd = [
            str(rerun_binary()),
            "--headless",
            # Vulkan only: the default also probes OpenGL through EGL, which needs more libraries.
            "--renderer",
            "vulkan",
            "--bind",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--window-size",
            f"{width}x{height}",
            "--hide-welcome-screen",
            *(str(p) for p in self.paths),
        ]
        if self._log is not None:
            self._log.close()
        log_path = self.log_file or tmp / "viewer.log"
        self._log = log_path.open("wb")
        # Its own session and process group: close() signals the group, so nothing it starts
        # outlives the harness either.
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )

    def _connect(self) -> None:
        from rerun.experimental import ViewerClient

        url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        last = ""
        while time.monotonic() < self._deadline:
            if self._proc is not None and self._proc.poll() is not None:
                raise ViewerError(
                    f"viewer exited with status {self._proc.returncode}:\n{self.log_tail()}"
                )
            try:
                client = ViewerClient.connect(url)
                client.get_state()
            except Exception as err:  # the gRPC server is not up yet
                last = str(err)
                time.sleep(_POLL_S)
                continue
            self._client = client
            return
        raise ViewerError(f"no answer from {url} in {self.timeout_s:.0f} s ({last})")

    def _stop_process(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for sig, grace_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(timeout=grace_s)
                break
            except subprocess.TimeoutExpired:
                continue
        # The group may hold children even after the leader exited.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)

    # -- driving the viewer -------------------------------------------------------------

    def remaining_s(self) -> float:
        """Seconds left before the overall timeout."""
        return max(0.0, self._deadline - time.monotonic())

    def _poll(self) -> Iterator[Any]:
        """Yield ``get_state()`` every 0.1 s until the timeout, then raise."""
        while True:
            if self._proc is not None and self._proc.poll() is not None:
                raise ViewerError(f"viewer exited while loading:\n{self.log_tail()}")
            yield self.client.get_state()
            if time.monotonic() >= self._deadline:
                raise ViewerError(
                    f"viewer state not reached in {self.timeout_s:.0f} s:\n{self.log_tail()}"
                )
            time.sleep(_POLL_S)

    def wait_loaded(self) -> LoadedRecording:
        """Wait until the active recording has fully arrived, and describe it.

        Loaded means: there is an active recording, the viewer's ``loading`` list is empty (the
        documented signal that a load finished), and its timelines and views are unchanged over
        two consecutive polls.
        """
        previous: LoadedRecording | None = None
        for state in self._poll():
            rec = next((r for r in state.recordings if r.store_id == state.active_recording), None)
            if rec is None or state.loading:
                previous = None
                continue
            current = LoadedRecording(
                store_id=rec.store_id,
                timelines={t.name: (t.time_type, t.start, t.end) for t in rec.timelines},
                views=sorted((v.view_class, v.name) for v in state.views),
                view_reports=[
                    f"{v.name}: {r.severity}: {r.summary}" for v in state.views for r in v.reports
                ],
            )
            if previous is not None and (current.timelines, current.views) == (
                previous.timelines,
                previous.views,
            ):
                return current
            previous = current
        raise AssertionError("unreachable")  # _poll raises on timeout

    def pause_at(self, loaded: LoadedRecording, timeline: str, time_s: float | None) -> int | None:
        """Pause the time cursor on ``timeline``, ``time_s`` seconds after its first time.

        With ``time_s=None`` the cursor goes to the timeline's last time, so everything logged
        is in view. A recording without that timeline (e.g. an empty one) is only paused, unless
        a time was asked for. Returns the cursor position set (ns or ticks), or None.
        """
        client = self.client
        if timeline not in loaded.timelines:
            if time_s is not None:
                raise ViewerError(
                    f"recording has no timeline {timeline!r} (has {sorted(loaded.timelines)})"
                )
            with contextlib.suppress(Exception):  # nothing to pause on an empty recording
                client.set_time(play_state="paused")
            return None
        kind, start, end = loaded.timelines[timeline]
        if start is None or end is None:
            raise ViewerError(f"timeline {timeline!r} holds no data")
        if time_s is None:
            target = end
        elif kind == "sequence":
            raise ViewerError(f"time_s needs a time-based timeline; {timeline!r} is a sequence")
        else:
            target = start + round(time_s * 1e9)
            if not start <= target <= end:
                raise ViewerError(
                    f"time_s={time_s} is outside {timeline!r}: 0 .. {(end - start) / 1e9:.3f} s"
                )
        if kind == "timestamp":
            client.set_time(timeline, timestamp=np.datetime64(target, "ns"), play_state="paused")
        elif kind == "duration":
            client.set_time(timeline, duration=np.timedelta64(target, "ns"), play_state="paused")
        else:
            client.set_time(timeline, sequence=target, play_state="paused")
        for state in self._poll():
            rec = next((r for r in state.recordings if r.store_id == loaded.store_id), None)
            if rec is not None and rec.current_timeline == timeline and rec.current_time == target:
                return target
        raise AssertionError("unreachable")

    def screenshot(self, out_png: Path) -> Path:
        """Write a PNG of the whole viewer window to ``out_png`` (on this machine)."""
        # The first paint after a seek may still upload textures; shoot twice, keep the second.
        self.client.take_screenshot()
        png: bytes = self.client.take_screenshot()
        if not png.startswith(b"\x89PNG"):
            raise ViewerError("viewer returned no PNG for the screenshot")
        out_png.parent.mkdir(parents=True, exist_ok=True)
        out_png.write_bytes(png)
        return out_png


@dataclass
class Capture:
    """A screenshot and what the viewer said about the recording in it."""

    png: Path
    recording: LoadedRecording
    #: Cursor position the screenshot was taken at (ns or ticks), if the timeline exists.
    cursor: int | None
    #: Viewer log lines at WARN or ERROR (the rasterizer warnings filtered out).
    warnings: list[str]


def capture_recording(
    rrd: Path,
    out_png: Path,
    *,
    size: tuple[int, int] = (1600, 1000),
    timeout_s: float = 60.0,
    time_s: float | None = None,
    timeline: str = "bag_time",
    blueprint: Path | None = None,
) -> Capture:
    """Like :func:`screenshot_recording`, but also return the viewer's report on the recording."""
    paths = [Path(rrd)] if blueprint is None else [Path(rrd), Path(blueprint)]
    with HeadlessViewer(paths, size=size, timeout_s=timeout_s) as viewer:
        loaded = viewer.wait_loaded()
        cursor = viewer.pause_at(loaded, timeline, time_s)
        viewer.screenshot(Path(out_png))
        warnings = [
            f"{entry.level} {entry.target}: {entry.message}"
            for entry in viewer.client.get_logs()
            if entry.level in ("WARN", "ERROR")
        ]
        return Capture(png=Path(out_png), recording=loaded, cursor=cursor, warnings=warnings)


def screenshot_recording(
    rrd: Path,
    out_png: Path,
    *,
    size: tuple[int, int] = (1600, 1000),
    timeout_s: float = 60.0,
    time_s: float | None = None,
    timeline: str = "bag_time",
    blueprint: Path | None = None,
) -> Path:
    """Open ``rrd`` in a headless viewer and write a screenshot of it to ``out_png``.

    Args:
        rrd: The recording (its embedded default blueprint, if any, is used).
        out_png: Where to write the PNG (``size`` pixels).
        size: Viewer window (width, height) in pixels.
        timeout_s: Limit for the whole run: start, load, seek and screenshot.
        time_s: Seconds after the first time on ``timeline`` to put the paused time cursor at;
            None puts it at the timeline's last time.
        timeline: The timeline to seek on.
        blueprint: An ``.rbl`` to use instead of the embedded blueprint. Its application id must
            be the recording's.

    Returns:
        ``out_png``.

    Raises:
        ViewerError: The viewer could not start (no Vulkan driver), exited, timed out, or the
            timeline or time does not exist in the recording.
    """
    return capture_recording(
        rrd,
        out_png,
        size=size,
        timeout_s=timeout_s,
        time_s=time_s,
        timeline=timeline,
        blueprint=blueprint,
    ).png


# -- is there anything on the screenshot? -------------------------------------------------


@dataclass(frozen=True)
class RenderMetrics:
    """Measures of a screenshot below the viewer's top bar (the views' area)."""

    #: Fraction of pixels that are clearly coloured (plot lines, images, state lanes); the
    #: viewer's own chrome is grey apart from small accents.
    colourful_fraction: float
    #: Distinct colours (12-bit bins holding >= 0.005% of the pixels) among the coloured
    #: pixels: anti-aliased plot lines and images give many, UI accents a handful.
    colourful_bins: int
    #: Fraction of the 16x10 tiles whose brightness varies (std > 6): structure across the
    #: screen instead of a mostly empty one.
    busy_tiles: float


#: Pass marks, calibrated on 1600x1000 screenshots (colourful fraction / bins / busy tiles).
#: Should fail: empty recording 0.0047/2/0.26, welcome screen 0.0025/1/0.23, catalog table
#: instead of the recording 0.0040/5/0.33, views whose origins hold no data 0.0000/0/0.31.
#: Should pass: image + 3 series + state lane 0.147/36/0.66, a grey image and one series
#: 0.0074/15/0.71. All three must pass; the selection panel's blue chip puts an empty viewer
#: near the colour-fraction mark, so the bins and busy tiles carry the margin there.
THRESHOLDS = RenderMetrics(colourful_fraction=0.005, colourful_bins=10, busy_tiles=0.45)


def render_metrics(png: Path | bytes) -> RenderMetrics:
    """Measure a viewer screenshot (a path or PNG bytes); see :class:`RenderMetrics`."""
    source = io.BytesIO(png) if isinstance(png, bytes) else Path(png)
    with Image.open(source) as img:
        rgb = np.asarray(img.convert("RGB"), dtype=np.int16)
    height = rgb.shape[0]
    body = rgb[int(height * 0.04) :]  # below the top bar and its orange "Software rasterizer"
    if body.size == 0:
        return RenderMetrics(0.0, 0, 0.0)
    hi, lo = body.max(axis=2), body.min(axis=2)
    colourful = ((hi - lo) >= 48) & (hi >= 64)
    q = body >> 4
    keys = (q[..., 0] * 256 + q[..., 1] * 16 + q[..., 2]).ravel()
    counts = np.bincount(keys[colourful.ravel()], minlength=4096)
    bins = int((counts >= 0.00005 * keys.size).sum())
    lum = body.mean(axis=2)
    rows, cols = 10, 16
    th, tw = lum.shape[0] // rows, lum.shape[1] // cols
    tiles = [
        lum[i * th : (i + 1) * th, j * tw : (j + 1) * tw].std()
        for i in range(rows)
        for j in range(cols)
    ]
    return RenderMetrics(
        colourful_fraction=float(colourful.mean()),
        colourful_bins=bins,
        busy_tiles=float(np.mean(np.asarray(tiles) > 6.0)),
    )


def looks_rendered(png: Path | bytes) -> tuple[bool, str]:
    """Say whether a screenshot shows data in its views, not a blank or error screen.

    Every measure in :class:`RenderMetrics` must reach its mark in :data:`THRESHOLDS`.
    Returns ``(ok, reason)``; the reason lists the measures, and the ones that failed.
    """
    m = render_metrics(png)
    t = THRESHOLDS
    failed = [
        name
        for name, ok in (
            ("colourful_fraction", m.colourful_fraction >= t.colourful_fraction),
            ("colourful_bins", m.colourful_bins >= t.colourful_bins),
            ("busy_tiles", m.busy_tiles >= t.busy_tiles),
        )
        if not ok
    ]
    figures = (
        f"colourful_fraction={m.colourful_fraction:.4f} (>= {t.colourful_fraction}), "
        f"colourful_bins={m.colourful_bins} (>= {t.colourful_bins}), "
        f"busy_tiles={m.busy_tiles:.2f} (>= {t.busy_tiles})"
    )
    if failed:
        return False, f"looks blank: {', '.join(failed)} too low; {figures}"
    return True, f"rendered: {figures}"

"""Test harness: a recording in the real Rerun viewer, run headless, and a check of its screenshot.

Not part of the product (nothing in ``contact_viewer`` imports it); pytest puts this folder
on ``sys.path`` (``pythonpath`` in ``pyproject.toml``).

* :class:`HeadlessViewer` starts the native viewer with ``--headless`` on a free loopback port
  (a :class:`contact_viewer.viewer.process.ViewerProcess`, as the product starts it), drives it
  through :class:`rerun.experimental.ViewerClient`, and always ends the viewer's process group
  on exit.
* :func:`screenshot_recording` opens one ``.rrd`` (optionally with an ``.rbl`` blueprint), waits
  until the viewer reports the recording fully loaded, pauses the time cursor at a known time and
  writes a PNG.
* :func:`looks_rendered` tells a screenshot with data in its views from a blank viewer, the
  welcome screen or a catalog table (see :data:`THRESHOLDS` for the calibration, made on
  Mesa's lavapipe).

The viewer needs a Vulkan driver; without a GPU, Mesa's software one (Debian
``mesa-vulkan-drivers``, "lavapipe") works. ``vulkan_missing`` says why one is missing.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from PIL import Image

from contact_viewer.errors import ViewerError
from contact_viewer.viewer.process import ViewerProcess, free_port, vulkan_missing

__all__ = [
    "THRESHOLDS",
    "Capture",
    "HeadlessViewer",
    "LoadedRecording",
    "RenderMetrics",
    "ViewCursor",
    "behind_tabs",
    "capture_recording",
    "columns",
    "cursor_spread",
    "cursor_x",
    "free_port",
    "locate",
    "looks_rendered",
    "measure_cursors",
    "render_metrics",
    "screenshot_recording",
    "view_key",
    "vulkan_missing",
]

_POLL_S = 0.1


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
        self._process: ViewerProcess | None = None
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
        """Start the viewer and wait until its control API answers (retries on port races)."""
        for path in self.paths:
            if not path.is_file():
                raise ViewerError("no such file to open in the viewer", path=path)
        self._deadline = time.monotonic() + self.timeout_s
        self._tmp = tempfile.TemporaryDirectory(prefix="contact-viewer-headless-")
        tmp = Path(self._tmp.name)
        width, height = self.size
        # A private config/data home keeps a user's viewer settings (UI zoom, persisted
        # blueprints, analytics prompts) out of the screenshots.
        self._process = ViewerProcess(
            ["--window-size", f"{width}x{height}", *(str(p) for p in self.paths)],
            headless=True,
            env={"XDG_CONFIG_HOME": str(tmp / "config"), "XDG_DATA_HOME": str(tmp / "data")},
            log_path=self.log_file or tmp / "viewer.log",
            timeout_s=self.timeout_s,
        )
        try:
            self._process.start()
        except ViewerError as err:
            self.close()
            raise ViewerError(f"headless viewer did not start: {err}") from err

    def close(self) -> None:
        """End the viewer's process group and release its temporary folder."""
        if self._process is not None:
            self._process.close()
            self._process = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    @property
    def client(self) -> Any:
        """The connected ``rerun.experimental.ViewerClient``."""
        if self._process is None or self._process.client is None:
            raise ViewerError("the headless viewer is not running")
        return self._process.client

    @property
    def port(self) -> int | None:
        """The viewer's gRPC port on 127.0.0.1, while it runs."""
        return self._process.port if self._process is not None else None

    @property
    def pid(self) -> int | None:
        """Process id of the viewer binary (also its process group id), while it runs."""
        return self._process.pid if self._process is not None else None

    def log_tail(self, max_chars: int = 2000) -> str:
        """Return the end of the viewer's stdout/stderr, for error messages."""
        return self._process.log_tail(max_chars) if self._process is not None else ""

    # -- driving the viewer -------------------------------------------------------------

    def remaining_s(self) -> float:
        """Seconds left before the overall timeout."""
        return max(0.0, self._deadline - time.monotonic())

    def _poll(self) -> Iterator[Any]:
        """Yield ``get_state()`` every 0.1 s until the timeout, then raise."""
        while True:
            if self._process is None or not self._process.alive():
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


def view_contents(origin: str, query: Sequence[str], entities: set[str]) -> set[str]:
    """The entities of ``entities`` a view whose origin is ``origin`` and whose contents are
    the entity-query rules ``query`` (as a blueprint's ``ViewContents`` holds them) takes in,
    by Rerun's rules: ``+``/``-`` rules, ``/**`` for a subtree, ``$origin``; the most specific
    rule wins (deeper path, then an exact path over a subtree), then the last one."""
    rules = []
    for i, raw in enumerate(query):
        text = raw.strip()
        include = not text.startswith("-")
        text = text.lstrip("+-").strip().replace("$origin", origin.rstrip("/"))
        subtree = text.endswith("/**")
        path = "/" + text.removesuffix("/**").strip("/")
        rules.append((path, subtree, include, i))

    def matches(rule: tuple[str, bool, bool, int], entity: str) -> bool:
        path, subtree, _, _ = rule
        return entity == path or (subtree and (path == "/" or entity.startswith(path + "/")))

    def specificity(rule: tuple[str, bool, bool, int]) -> tuple[int, int, int]:
        path, subtree, _, i = rule
        return (len([p for p in path.split("/") if p]), 0 if subtree else 1, i)

    out = set()
    for entity in entities:
        hits = [r for r in rules if matches(r, entity)]
        if hits and max(hits, key=specificity)[2]:
            out.add(entity)
    return out


# -- where is the time cursor in each view? --------------------------------------------------

#: The viewer's own time cursor (plots and lanes): a light grey line (every channel at least
#: this bright, the channels within :data:`_CURSOR_GREY_SPREAD` of each other)...
_CURSOR_GREY_MIN = 130
_CURSOR_GREY_SPREAD = 24
#: ... or the line the product draws on its spectrogram images (``viewer.mel.CURSOR_COLOR``).
SPECTROGRAM_CURSOR = (0, 200, 255)
_SPECTROGRAM_CURSOR_TOLERANCE = 60
#: A column holds the cursor when this share of the view's rows has a cursor-coloured pixel.
CURSOR_MIN_SHARE = 0.35


@dataclass(frozen=True)
class ViewCursor:
    """One view on the screen and the column of its time cursor.

    Attributes:
        name: the view's name; ``view_class`` its class (``TimeSeries``, ``2D``, ...);
            ``view_id`` its id (32 hex digits, as ``get_state()`` reports it).
        rect: (left, top, width, height) in window pixels (where its own screenshot sits in
            the viewer's).
        cursor_x: the cursor's column in window pixels (the centre of the line), or None
            when no line was found.
    """

    name: str
    view_class: str
    rect: tuple[int, int, int, int]
    cursor_x: float | None
    view_id: str = ""


def cursor_x(rgb: np.ndarray, min_share: float = CURSOR_MIN_SHARE) -> float | None:
    """The column (pixels, fractional: the centre of a line 1-3 px wide) of the time cursor in
    one view's picture (an (H, W, 3) array), or None.

    The cursor is the column with the most cursor-coloured pixels (the viewer's light grey
    line, or :data:`SPECTROGRAM_CURSOR` on a spectrogram image), when they cover at least
    ``min_share`` of the rows; the columns within 80 % of that count are averaged, weighted.
    """
    px = rgb.astype(np.int16)
    hi, lo = px.max(axis=2), px.min(axis=2)
    grey = (lo >= _CURSOR_GREY_MIN) & (hi - lo <= _CURSOR_GREY_SPREAD)
    blue = np.abs(px - np.asarray(SPECTROGRAM_CURSOR, np.int16)).max(axis=2) <= (
        _SPECTROGRAM_CURSOR_TOLERANCE)
    counts = (grey | blue).sum(axis=0).astype(float)
    if counts.size == 0 or counts.max() < min_share * rgb.shape[0]:
        return None
    best = int(counts.argmax())
    lo_x, hi_x = best, best
    while lo_x > 0 and counts[lo_x - 1] >= 0.8 * counts[best]:
        lo_x -= 1
    while hi_x < counts.size - 1 and counts[hi_x + 1] >= 0.8 * counts[best]:
        hi_x += 1
    cols = np.arange(lo_x, hi_x + 1)
    return float((cols * counts[cols]).sum() / counts[cols].sum())


def locate(part: np.ndarray, whole: np.ndarray) -> tuple[int, int] | None:
    """Where (left, top) ``part`` (an (h, w, 3) crop) sits in ``whole`` (pixels), or None.

    A crop is found by one of its busiest rows (a 24-pixel run matched exactly, then the
    whole row within 8 levels a channel), then checked on a few more rows.
    """
    h, w = part.shape[:2]
    if h > whole.shape[0] or w > whole.shape[1] or h == 0 or w < 24:
        return None
    a = part.astype(np.int16)
    b = whole.astype(np.int16)
    variation = np.abs(np.diff(a, axis=1)).sum(axis=(1, 2))
    rows = [int(r) for r in np.argsort(variation)[::-1][:3]]
    probe = a[rows[0], :24]
    windows = np.lib.stride_tricks.sliding_window_view(b, (24, 3), axis=(1, 2))[:, :, 0]
    hits = np.argwhere(np.abs(windows - probe).max(axis=(2, 3)) <= 8)
    checks = [rows[0], *rows[1:], h // 2, h - 1]
    for y, x in hits:
        top, left = int(y) - rows[0], int(x)
        if top < 0 or top + h > b.shape[0] or left + w > b.shape[1]:
            continue
        if all(np.abs(b[top + r, left:left + w] - a[r]).mean() <= 8 for r in checks):
            return left, top
    return None


def columns(views: Sequence[ViewCursor], tolerance_px: int = 3) -> list[list[ViewCursor]]:
    """The views stacked in one column (same left edge and width within ``tolerance_px``,
    one above the other), in screen order; each column holds at least two views."""
    groups: list[list[ViewCursor]] = []
    for view in sorted(views, key=lambda v: (v.rect[0], v.rect[1])):
        for group in groups:
            left, _, width, _ = group[0].rect
            if abs(view.rect[0] - left) <= tolerance_px and abs(view.rect[2] - width) <= (
                    tolerance_px):
                group.append(view)
                break
        else:
            groups.append([view])
    return [sorted(g, key=lambda v: v.rect[1]) for g in groups if len(g) > 1]


def cursor_spread(column: Sequence[ViewCursor]) -> float | None:
    """The spread (pixels) of the cursor's column down one column of views, or None when
    fewer than two of them show a cursor."""
    xs = [v.cursor_x for v in column if v.cursor_x is not None]
    return max(xs) - min(xs) if len(xs) > 1 else None


def measure_cursors(viewer: HeadlessViewer, full_png: Path) -> list[ViewCursor]:
    """Every visible view of ``viewer`` with its rectangle in the window and the column of its
    time cursor (see :func:`cursor_x`), from its own screenshot placed in ``full_png`` (the
    whole window, shot just before at the same time). Views not found in it are left out."""
    with Image.open(full_png) as img:
        whole = np.asarray(img.convert("RGB"))
    behind = behind_tabs(viewer.client.get_blueprint().blueprint)
    found = []
    for view in viewer.client.get_state().views:
        if not view.visible or view_key(view.view_id) in behind:
            continue  # (asking for a view that is not painted puts an error on the screen)
        png = viewer.client.take_screenshot(view.view_id)
        with Image.open(io.BytesIO(png)) as img:
            part = np.asarray(img.convert("RGB"))
        where = locate(part, whole)
        if where is None:
            continue
        x = cursor_x(part)
        found.append(ViewCursor(view.name, view.view_class,
                                (where[0], where[1], part.shape[1], part.shape[0]),
                                None if x is None else x + where[0], view_key(view.view_id)))
    return found


def behind_tabs(blueprint: dict[str, Any]) -> set[str]:
    """The views (:func:`view_key`) in a tab behind another, from a blueprint as
    ``ViewerClient.get_blueprint().blueprint`` gives it (entity path -> archetype -> fields)."""
    containers = {path: fields["ContainerBlueprint"] for path, fields in blueprint.items()
                  if "ContainerBlueprint" in fields}

    def below(path: str) -> Iterator[str]:
        if path.startswith("/view/"):
            yield view_key(path.removeprefix("/view/"))
        for child in containers.get(path, {}).get("contents", []):
            yield from below(child)

    hidden: set[str] = set()
    for container in containers.values():
        contents = list(container.get("contents", []))
        if container.get("container_kind") == "Tabs" and contents:
            active = container.get("active_tab") or contents[0]
            for child in contents:
                if child != active:
                    hidden |= set(below(child))
    return hidden


def view_key(view_id: str) -> str:
    """A view id as 32 lower-case hex digits (a blueprint's ``/view/<uuid>`` or
    ``get_state()``'s form)."""
    return view_id.replace("-", "").lower()

"""Pictures of the viewer for the README: the demo bags in the real viewer, headless.

Recipes::

    # the README's pictures (docs/images/*.png), at 1920x1080 and 1280x800
    python examples/screenshots.py docs/images

    # one size, keeping the demo bags and recordings to look at them
    python examples/screenshots.py /tmp/shots --size 1280x800 --work /tmp/shots-work

It writes the demo bags (``contact-viewer demo`` and ``demo --model-demo``), records three
layouts and shoots each in the native Rerun viewer started headless (a software Vulkan
driver is enough: Debian ``mesa-vulkan-drivers``):

* ``default``: the demo probe bag, ``contact-viewer BAG`` (the default layout);
* ``model``: the same bag with the model ``demo --model-demo`` trains (``contact-viewer BAG
  --model DIR``: class probabilities, the prediction lane, errors);
* ``evaluation``: ``evaluate``'s summary recording of the robot demo bags.

Each picture is checked before it is kept (:func:`check_shot`): it must not look blank,
no view may report a problem, every view the recording's own blueprint names must be in the
viewer's, every view's origin and contents must hold data, and the views stacked in a column
on the shared time axis must show the time cursor at one x (within :data:`ALIGN_PX`, measured
in each view's own screenshot, see ``viewer_harness.measure_cursors``). A failed check exits
1 naming the picture and the problem. The PNGs are quantised to 256 colours (a screenshot of the viewer loses
nothing visible), about 100-200 KB each.

The time cursor is paused :data:`CURSOR_S` seconds into the bag, inside the first contact.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from PIL import Image

from contact_viewer.commands.demo import DemoSettings, ModelDemoSettings, demo, model_demo
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, view_bags
from contact_viewer.errors import ContactViewerError

# The headless-viewer harness the tests use (pytest puts tests/support on the path itself).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))
from viewer_harness import (
    HeadlessViewer,
    ViewCursor,
    columns,
    cursor_spread,
    measure_cursors,
    render_metrics,
    view_contents,
    view_key,
    vulkan_missing,
)

#: The layouts shot, in the README's order.
LAYOUTS = ("default", "model", "evaluation")
#: Window sizes (width, height), pixels.
SIZES = ((1920, 1080), (1280, 800))
#: Seconds from the bag's start where the time cursor is paused (inside the demo's first prod).
CURSOR_S = 3.5
#: The timeline the cursor is put on when the recording has no duration timeline.
WALL_TIMELINE = "bag_time"
#: Views stacked in one column on the shared time axis must show the time cursor within this
#: many pixels of each other (issue 16).
ALIGN_PX = 3.0
#: Viewer reports that say the machine has no sound card, not that a view is wrong; the
#: shots run the viewer with ALSA's null device (:func:`silent_audio`), so none is expected.
_NO_AUDIO_DEVICE = "audio output device"


@dataclass(frozen=True)
class ViewInfo:
    """One view: its class (``TimeSeries``, ``2D``...), name, origin entity and contents
    (entity-query rules, as the blueprint has them; empty when not known); its id (32 hex
    digits) and whether its time axis is linked to the shared one (``LinkToGlobal``)."""

    view_class: str
    name: str
    origin: str
    query: tuple[str, ...] = field(default=(), compare=False)
    view_id: str = field(default="", compare=False)
    shared_time: bool = field(default=False, compare=False)


@dataclass
class Shot:
    """One picture and what was wrong with it (nothing: ``problems`` is empty)."""

    layout: str
    size: tuple[int, int]
    png: Path
    #: The views the viewer showed (from its ``get_state()``).
    views: list[ViewInfo] = field(default_factory=list)
    #: Where each view sat and where its time cursor was (window pixels).
    cursors: list[ViewCursor] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


# -- the recordings -------------------------------------------------------------------------


def make_recordings(work: Path, progress: Progress | None = None) -> dict[str, Path]:
    """Write the demo bags and record each layout of :data:`LAYOUTS` into ``work``.

    Returns layout name -> ``.rrd``. Bags already written are reused.
    """
    progress = progress or Progress()
    work = Path(work).resolve()
    work.mkdir(parents=True, exist_ok=True)
    rrd = Path("recordings")
    # Run from inside ``work`` with relative paths: the pictures show ``demo/...bag`` and
    # ``model-demo/model``, not where this machine keeps its temporary files.
    with contextlib.chdir(work):
        shown = demo(DemoSettings(out=Path("demo"),
                                  output=ViewerOutput(save=rrd / "default.rrd")), progress)
        bag = shown.shown[0].bag
        run = model_demo(ModelDemoSettings(out=Path(),
                                           output=ViewerOutput(save=rrd / "evaluate")),
                         progress)
        if run.exit_status != 0:
            raise ContactViewerError(f"demo --model-demo failed (exit status {run.exit_status})")
        view_bags([bag], ViewCommandSettings(output=ViewerOutput(save=rrd / "model.rrd"),
                                             model=Path("model-demo") / "model"), progress)
    return {"default": work / rrd / "default.rrd", "model": work / rrd / "model.rrd",
            "evaluation": work / rrd / "evaluate" / "evaluation.rrd"}


# -- what a recording should show ------------------------------------------------------------


def blueprint_views(rrd: Path) -> list[ViewInfo]:
    """The views of the last blueprint saved in ``rrd`` (what the product last asked the
    viewer to show; ``tune`` sends one after every change)."""
    import rerun.chunk as rc

    reader = rc.RrdReader(str(rrd))
    latest: tuple[Any, list[ViewInfo]] | None = None
    for entry in reader.blueprints():
        sent = None
        found: dict[str, tuple[str, str, str]] = {}
        queries: dict[str, tuple[str, ...]] = {}
        linked: set[str] = set()
        for chunk in reader.stream(store=entry).to_chunks():
            entity = str(chunk.entity_path)
            for row in chunk.to_record_batch().to_pylist():
                sent = max(sent, row.get("log_time")) if sent is not None else row.get("log_time")
                cls = row.get("ViewBlueprint:class_identifier")
                if cls:
                    found[entity] = (cls[0], (row.get("ViewBlueprint:display_name") or [""])[0],
                                     (row.get("ViewBlueprint:space_origin") or ["/"])[0])
                if (row.get("TimeAxis:link") or [None])[0] == _LINK_TO_GLOBAL:
                    linked.add(entity.removesuffix("/TimeAxis"))
                if row.get("ViewContents:query") is not None:
                    queries[entity.removesuffix("/ViewContents")] = tuple(
                        row["ViewContents:query"])
        views = [ViewInfo(*info, query=queries.get(entity, ("$origin/**",)),
                          view_id=view_key(entity.rsplit("/", 1)[-1]),
                          shared_time=entity in linked)
                 for entity, info in found.items()]
        if latest is None or (sent is not None and (latest[0] is None or sent > latest[0])):
            latest = (sent, views)
    return sorted(latest[1] if latest else [], key=lambda v: (v.name, v.view_class))


#: ``TimeAxis:link`` of a view whose time axis is the shared one (``rrb.TimeAxis(link=
#: "LinkToGlobal")``).
_LINK_TO_GLOBAL = 2


def recorded_entities(rrd: Path) -> set[str]:
    """Entity paths holding data in ``rrd``'s recording (not its blueprint)."""
    import rerun.chunk as rc

    reader = rc.RrdReader(str(rrd))
    return {str(chunk.entity_path) for entry in reader.recordings()
            for chunk in reader.stream(store=entry).to_chunks()}


def shown_entities(view: ViewInfo, entities: set[str]) -> set[str]:
    """The entities of ``entities`` a view's contents take in (Rerun's entity-query rules)."""
    return view_contents(view.origin, view.query, entities)


def has_data(origin: str, entities: set[str]) -> bool:
    """Whether ``origin`` or an entity below it holds data."""
    root = origin.rstrip("/")
    return any(e == origin or e.startswith(root + "/") for e in entities)


# -- shooting -------------------------------------------------------------------------------


@contextlib.contextmanager
def silent_audio() -> Iterator[None]:
    """While inside, viewers started play sound into ALSA's null device (a machine with no
    sound card otherwise shows an audio-device error over the views)."""
    with tempfile.TemporaryDirectory(prefix="contact-viewer-alsa-") as tmp:
        conf = Path(tmp) / "asound.conf"
        conf.write_text("pcm.!default { type null }\n", encoding="utf-8")
        saved = os.environ.get("ALSA_CONFIG_PATH")
        os.environ["ALSA_CONFIG_PATH"] = str(conf)
        try:
            yield
        finally:
            if saved is None:
                os.environ.pop("ALSA_CONFIG_PATH", None)
            else:
                os.environ["ALSA_CONFIG_PATH"] = saved


def shoot(rrd: Path, png: Path, size: tuple[int, int], *, layout: str = "",
          blueprint: Path | None = None, time_s: float | None = CURSOR_S,
          timeout_s: float = 120.0) -> Shot:
    """Open ``rrd`` (with ``blueprint``, a .rbl, instead of its own when given) in a headless
    viewer of ``size`` pixels, pause the cursor ``time_s`` seconds into the bag (a recording
    without time: wherever it is), write ``png`` and check it (:func:`check_shot`)."""
    paths = [rrd] if blueprint is None else [rrd, blueprint]
    with silent_audio(), HeadlessViewer(paths, size=size, timeout_s=timeout_s) as viewer:
        loaded = viewer.wait_loaded()
        timeline = next((name for name, (kind, _, _) in loaded.timelines.items()
                         if kind == "duration"), WALL_TIMELINE)
        viewer.pause_at(loaded, timeline, time_s if timeline in loaded.timelines else None)
        viewer.screenshot(png)
        cursors = measure_cursors(viewer, png)
        state = viewer.client.get_state()
        logged = [f"viewer {e.level}: {e.message}" for e in viewer.client.get_logs()
                  if e.level in ("WARN", "ERROR")]
    views = [ViewInfo(v.view_class, v.name, v.origin) for v in state.views]
    reports = [f"view {v.name!r}: {r.severity}: {r.summary}" for v in state.views
               for r in v.reports]
    hidden = [f"view {v.name!r} is hidden" for v in state.views if not v.visible]
    shot = Shot(layout or rrd.stem, size, png, views, cursors)
    shot.problems = check_shot(png, views, reports + hidden + logged, blueprint_views(rrd),
                               recorded_entities(rrd), cursors)
    return shot


#: A picture is blank when this share of its views' area (below the top bar, above the time
#: panel's last row) has one colour (5 bits a channel)...
BLANK_DOMINANT = 0.9
#: ... or when fewer than this share of its 16x10 tiles vary in brightness (``busy_tiles`` of
#: ``viewer_harness.render_metrics``). Measured at 1280x800 and 1920x1080: the default and
#: model layouts 0.59 / 0.91-0.96, the evaluation summary 0.65-0.68 / 0.68-0.84; the default
#: layout with no data 0.97 / 0.36, an image view showing a broken frame 0.93 / 0.50.
BLANK_BUSY_TILES = 0.45


def blank_reason(png: Path) -> str | None:
    """Why ``png`` looks blank (one colour nearly everywhere, or no structure), or None."""
    import numpy as np

    with Image.open(png) as img:
        rgb = np.asarray(img.convert("RGB"), dtype=np.int32)
    height = rgb.shape[0]
    body = rgb[int(height * 0.04) : int(height * 0.96)] >> 3
    keys = (body[..., 0] * 1024 + body[..., 1] * 32 + body[..., 2]).ravel()
    dominant = float(np.bincount(keys).max() / keys.size)
    busy = render_metrics(png).busy_tiles
    if dominant >= BLANK_DOMINANT or busy < BLANK_BUSY_TILES:
        return (f"one colour covers {dominant:.0%} of the views (blank from "
                f"{BLANK_DOMINANT:.0%}), {busy:.0%} of the tiles vary (blank under "
                f"{BLANK_BUSY_TILES:.0%})")
    return None


def misaligned(cursors: Sequence[ViewCursor], expected: Sequence[ViewInfo],
               limit_px: float = ALIGN_PX) -> list[str]:
    """One line per column of views stacked on the shared time axis (two or more of its views
    linked, ``ViewInfo.shared_time``) whose views show the time cursor more than ``limit_px``
    apart; every view of such a column that shows a cursor counts (an image under the plots
    too)."""
    shared = {v.view_id for v in expected if v.shared_time}
    problems = []
    for column in columns(cursors):
        if sum(v.view_id in shared for v in column) < 2:
            continue
        spread = cursor_spread(column)
        if spread is not None and spread > limit_px:
            where = ", ".join(f"{v.cursor_x:.0f} in {v.name!r}" for v in column
                              if v.cursor_x is not None)
            problems.append(f"misaligned stack: the time cursor is at x = {where} "
                            f"({spread:.0f} px apart, at most {limit_px:g})")
    return problems


def check_shot(png: Path, shown: Sequence[ViewInfo], reports: Sequence[str],
               expected: Sequence[ViewInfo], entities: set[str],
               cursors: Sequence[ViewCursor] = ()) -> list[str]:
    """What is wrong with a picture: nothing (an empty list) or one line per problem.

    Args:
        png: the screenshot.
        shown: the views the viewer reported.
        reports: the problems the viewer reported (a view's warning or error icon, a hidden
            view, a warning or error in its log, shown over the views).
        expected: the views the recording's blueprint names, with their contents.
        entities: the entity paths holding data in the recording.
        cursors: where each view sat and showed the time cursor (:func:`misaligned`).
    """
    problems: list[str] = []
    blank = blank_reason(png)
    if blank is not None:
        problems.append(f"blank: {blank}")
    problems += [r for r in reports if _NO_AUDIO_DEVICE not in r]
    names = {(v.view_class, v.name) for v in shown}
    problems += [f"lost view {v.name!r} ({v.view_class} of {v.origin})" for v in expected
                 if (v.view_class, v.name) not in names]
    contents = {(v.view_class, v.name): v for v in expected}
    for view in shown:
        if not has_data(view.origin, entities):
            problems.append(f"view {view.name!r}: no data under {view.origin}")
        elif (view.view_class, view.name) in contents and not shown_entities(
                contents[(view.view_class, view.name)], entities):
            problems.append(f"view {view.name!r}: its contents hold no data "
                            f"({', '.join(contents[(view.view_class, view.name)].query)})")
    return problems + misaligned(cursors, expected)


def compress(png: Path) -> int:
    """Quantise ``png`` to 256 colours in place; its size in bytes after."""
    with Image.open(png) as img:
        small = img.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                            dither=Image.Dither.NONE)
    small.save(png, optimize=True)
    return png.stat().st_size


def shoot_all(recordings: dict[str, Path], out: Path,
              sizes: Sequence[tuple[int, int]] = SIZES) -> list[Shot]:
    """Shoot every recording at every size into ``out/LAYOUT_WxH.png``, compressed."""
    shots = []
    for layout, rrd in recordings.items():
        for width, height in sizes:
            time_s = None if layout == "evaluation" else CURSOR_S
            shot = shoot(rrd, out / f"{layout}_{width}x{height}.png", (width, height),
                         layout=layout, time_s=time_s)
            compress(shot.png)
            shots.append(shot)
    return shots


# -- the command line -----------------------------------------------------------------------


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        msg = f"size {text!r} must look like 1920x1080"
        raise argparse.ArgumentTypeError(msg) from None
    return width, height


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="folder of the PNGs (e.g. docs/images)")
    parser.add_argument("--size", type=_size, action="append",
                        help="window size WxH (repeatable; default 1920x1080 and 1280x800)")
    parser.add_argument("--work", type=Path,
                        help="folder for the demo bags and recordings (default: a temporary one)")
    args = parser.parse_args(argv)
    missing = vulkan_missing()
    if missing:
        print(f"screenshots: the viewer cannot render here: {missing}", file=sys.stderr)
        return 2
    with contextlib.ExitStack() as stack:
        work = args.work or Path(stack.enter_context(
            tempfile.TemporaryDirectory(prefix="contact-viewer-shots-")))
        try:
            recordings = make_recordings(work, Progress(stream=sys.stderr))
            shots = shoot_all(recordings, args.out, args.size or SIZES)
        except ContactViewerError as err:
            print(f"screenshots: {err}", file=sys.stderr)
            return 1
    failed = 0
    for shot in shots:
        kb = shot.png.stat().st_size / 1024
        print(f"{shot.png} ({kb:.0f} KB): " + ("; ".join(shot.problems) or "ok"))
        failed += bool(shot.problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Latency of ``contact-viewer tune``: a parameter change -> intervals and thresholds re-logged.

In-process, as ``contact-viewer tune`` runs: a synthetic bag (15 s by default; ``--bag``: an
existing one, e.g. the long bags in ``/tmp/contact-viewer-bench/``) is opened with
``viewer.tune.open_live_tune`` and the CLI's layout (``viewer.layout.TuneLayout``, sent after
every change; ``--no-layout`` leaves it out), its recording going to an .rrd file (default), to
memory, or to a real headless viewer over gRPC; then parameters are stepped up and down
(alpha, beta, delta_min, gamma; smoothing on request) through the command front end
(``cli.tune_commands.TuneCommands``) and each change's latency is taken from the session
model: from the command to the new generation (threshold lines and interval lane on their own
entities) logged, the layout sent and the recording *flushed* to the sink. The atomic save of
the label file that follows each change is timed separately, and so are edits at the time
cursor (a split at a contact's middle, then the merge back). The resident memory of this
process and its children (the headless viewer of ``--sink viewer``) is summed and sampled
every 0.2 s (``tree_rss.TreeRss``); ``--profile FILE`` writes a cProfile of the timed changes
and prints where their time goes.

    .venv/bin/python benchmarks/bench_tune.py            # 15 s bag, .rrd sink, 60 changes
    .venv/bin/python benchmarks/bench_tune.py --sink viewer --smoothing
    .venv/bin/python benchmarks/bench_tune.py --bag BAG --sink viewer --profile tune.prof

:func:`measure_live` gives the figures of one bag as a dict, for other benchmarks' tables.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import rerun as rr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from tree_rss import TreeRss

from blueprints import paths
from contact_viewer.cli.tune_commands import TuneCommands
from contact_viewer.segments.segment import segment_audio
from contact_viewer.session.settings import SessionSettings
from contact_viewer.synthetic import BagSpec, write_bag
from contact_viewer.viewer.layout import TuneLayout
from contact_viewer.viewer.sinks import companion_stream
from contact_viewer.viewer.tune import LiveTune, live_viewer_limits, open_live_tune

TARGET_MS = 100.0


def _summary(name: str, values: list[float]) -> str:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return (f"{name:34s} median {statistics.median(values):7.2f} ms   p90 {p90:7.2f} ms   "
            f"max {max(values):7.2f} ms   (n={len(values)})")


@dataclass
class Figures:
    """One run's timings, milliseconds, and the session's opening, seconds."""

    open_s: float = 0.0
    generations: int = 0
    sample_rate: float = 0.0
    latencies: list[float] = field(default_factory=list)
    saves: list[float] = field(default_factory=list)
    edits: list[float] = field(default_factory=list)
    seg_ms: list[float] = field(default_factory=list)
    layout_sent: bool = True
    #: Seconds from the start of the opening to the last camera frame logged (the frames'
    #: own pass, after the session opened), and how many of the changes and edits were
    #: timed while that pass still ran.
    frames_s: float = 0.0
    timed_during_frames: int = 0
    frames_logged: str = "none"  # FramePass.describe()


def _edits(live: LiveTune, n: int) -> list[float]:
    """``n`` edits at a contact's middle (split, then merge back, ...): shown_ms each."""
    session = live.session
    contact = next((s for s in session.doc.segments if s.contact and s.duration_s > 0.5), None)
    if contact is None:
        return []
    middle = (contact.start_s + contact.end_s) / 2
    return [session.edit("split", middle).shown_ms if k % 2 == 0 else
            session.edit("merge", middle - 0.1).shown_ms for k in range(n)]


def _run(bag: Path, tmp: Path, *, sink: str, changes: int, smoothing: bool, layout_on: bool,
         edits: int, profile: Path | None, rss: TreeRss | None = None) -> Figures:
    """One run; ``rss`` is stopped before the full path's timing (its pass over the whole
    signal is not the session's memory)."""
    rec = rr.RecordingStream(paths.APP_ID, recording_id="tune-bench")
    rec.set_log_time_enabled(False)
    viewer = None
    client = None
    if sink == "file":
        rec.save(tmp / "bench.rrd")
    elif sink == "null":
        rec.save(os.devnull)
    elif sink == "memory":
        rec.memory_recording()
    else:
        from contact_viewer.viewer.process import LIVE_VIEWER_ENV, OWN_WINDOW_ARGS, ViewerProcess

        # The viewer of tune with a display (open_live's windowed one: no server history),
        # headless here for want of a screen.
        viewer = ViewerProcess(OWN_WINDOW_ARGS, headless=True, env=LIVE_VIEWER_ENV).start()
        client = viewer.client
        rec.connect_grpc(viewer.url)
    out = Figures()
    try:
        # A recording kept in memory takes no layout (as in tune without a viewer).
        layout = TuneLayout("audio") if layout_on and sink != "memory" else None
        out.layout_sent = layout is not None
        opening = cProfile.Profile() if profile is not None else None
        if opening is not None:
            opening.enable()
        # The frames as ``commands.tune.open_tune`` sends them: a pass of their own after
        # the session opened, on a stream of their own to a viewer, into the file otherwise.
        # A viewer's are thinned to its budget (``viewer.frame_budget``), as tune's.
        frames_to = (companion_stream(rec, viewer.url) if viewer is not None
                     else rec if sink in ("file", "null") else None)
        budget, omit = (live_viewer_limits(layout) if viewer is not None and layout is not None
                        else (None, frozenset[str]()))
        started = time.perf_counter()
        live = open_live_tune(bag, rec, settings=SessionSettings(labels_dir=tmp / "labels"),
                              user="bench", client=client, layout=layout,
                              on_roles=(lambda roles: layout.send_first(rec, roles))
                              if layout is not None else None, frames_to=frames_to,
                              frames_budget_bytes=budget, omit=omit)
        out.open_s = time.perf_counter() - started
        if opening is not None and profile is not None:
            opening.disable()
            opening.dump_stats(f"{profile}.open")
        commands = TuneCommands(live)
        session = live.session
        params = ["alpha_offset", "beta_factor", "delta_min_s", "gamma_squeeze_s"]
        if smoothing:
            params.append("smoothing_s")
        for _ in range(3):  # warm-up (first calls allocate, import lazily)
            commands.execute("step alpha_offset +1")
            commands.execute("step alpha_offset -1")
        session.stats.latencies_ms.clear()
        session.stats.save_ms.clear()
        steps = [f"step {params[(i // 2) % len(params)]} {'+1' if i % 2 == 0 else '-1'}"
                 for i in range(changes)]
        profiler = cProfile.Profile() if profile is not None else None
        if profiler is not None:
            profiler.enable()
        for command in steps:
            answer = commands.execute(command)
            if not answer.ok:
                print(f"refused: {command}: {answer.message}", file=sys.stderr)
        if profiler is not None and profile is not None:
            profiler.disable()
            profiler.dump_stats(str(profile))
        out.latencies = list(session.stats.latencies_ms)
        out.saves = list(session.stats.save_ms)
        out.edits = _edits(live, edits)
        if live.frames is not None:
            out.timed_during_frames = (len(out.latencies) + len(out.edits)
                                       if live.frames.running else 0)
            live.end_frames(wait=True)  # the tree's peak holds every frame
            assert live.frames.finished_s is not None
            out.frames_s = out.open_s + live.frames.finished_s
            out.frames_logged = live.frames.describe()
        else:
            out.frames_s = out.open_s
        if rss is not None:
            rss.stop()
        for _ in range(5):
            t = time.perf_counter()
            segment_audio(session.signal, session.sample_rate, params=session.params,
                          label="leaf")
            out.seg_ms.append((time.perf_counter() - t) * 1e3)
        out.generations = session.generation.number
        out.sample_rate = session.sample_rate
    finally:
        rec.flush(timeout_sec=10.0)
        rec.disconnect()
        if viewer is not None:
            viewer.close()
    return out


def measure_live(bag: Path, *, sink: str = "viewer", changes: int = 40, edits: int = 10
                 ) -> dict[str, float]:
    """``tune BAG`` in-process (:func:`main`'s run) with a headless viewer by default.

    Returns ``ready_s`` (bag read and logged, session open; in this process, so no process
    start or imports, unlike ``bench_annotate.measure_live``'s child), ``slider_median_ms`` /
    ``slider_max_ms`` (a step of a threshold's parameter to re-logged and flushed),
    ``edit_ms`` / ``edit_max_ms`` (split or merge at a contact, the same), ``save_ms`` (the
    label file's atomic save after each change, median) and ``tree_rss_mb`` (the largest sum
    of the current RSS of this process and its children, sampled every 0.2 s while it ran,
    MB; what this process already held, e.g. a calling benchmark's imports, is counted).
    """
    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp_name:
        rss = TreeRss().start()
        out = _run(Path(bag), Path(tmp_name), sink=sink, changes=changes, smoothing=False,
                   layout_on=True, edits=edits, profile=None, rss=rss)
    return {"ready_s": out.open_s, "frames_s": out.frames_s,
            "timed_during_frames": float(out.timed_during_frames),
            "slider_median_ms": statistics.median(out.latencies),
            "slider_max_ms": max(out.latencies), "edit_ms": statistics.median(out.edits),
            "edit_max_ms": max(out.edits), "save_ms": statistics.median(out.saves),
            "tree_rss_mb": rss.peak_mb}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns 0 when the median latency is under ``TARGET_MS``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0,
                        help="synthetic bag's length, seconds")
    parser.add_argument("--bag", type=Path, help="an existing bag instead of a synthetic one")
    parser.add_argument("--changes", type=int, default=60, help="parameter changes to time")
    parser.add_argument("--edits", type=int, default=10, help="edits to time (split / merge)")
    parser.add_argument("--sink", choices=["file", "null", "memory", "viewer"], default="file",
                        help="where the recording goes (null: an .rrd to /dev/null; viewer: a "
                             "real headless viewer)")
    parser.add_argument("--smoothing", action="store_true",
                        help="also step smoothing_s (a new E(t) entity is logged each new value)")
    parser.add_argument("--no-layout", action="store_true",
                        help="send no layout after the changes (every generation stays visible)")
    parser.add_argument("--profile", type=Path,
                        help="write a cProfile of the timed changes here (and of the "
                             "session's opening to FILE.open) and print their top")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp_name:
        rss = TreeRss().start()
        tmp = Path(tmp_name)
        bag = args.bag
        if bag is None:
            contacts = tuple((s, s + 2.5) for s in range(3, int(args.duration) - 3, 6))
            bag = write_bag(tmp / "bench_leaf1.bag", BagSpec(
                duration_s=args.duration, contacts=contacts, width=160, height=120,
                fps=10.0)).path
        out = _run(bag, tmp, sink=args.sink, changes=args.changes, smoothing=args.smoothing,
                   layout_on=not args.no_layout, edits=args.edits, profile=args.profile,
                   rss=rss)

    what = bag.name if args.bag is not None else f"{args.duration:g} s"
    print(f"bag: {what}, {out.sample_rate:g} Hz; sink: {args.sink}; layout "
          f"{'sent after each change' if out.layout_sent else 'not sent'}; session opened "
          f"(bag read + logged) in {out.open_s:.2f} s, its camera frames all logged at "
          f"{out.frames_s:.2f} s ({out.timed_during_frames} of the timed changes and edits "
          f"while they were); {out.generations} generations")
    print(f"camera frames: {out.frames_logged}")
    print(_summary("change -> re-logged + flushed", out.latencies))
    print(_summary("  segment_audio from the audio", out.seg_ms))
    print(_summary("atomic save of the label file", out.saves))
    print(_summary("change -> re-logged + saved", [a + b for a, b in
                                                    zip(out.latencies, out.saves, strict=True)]))
    if out.edits:
        print(_summary("edit (split / merge) -> re-logged", out.edits))
    print(f"tree RSS (this process and its children): peak {rss.peak_mb:.0f} MB, "
          f"last {rss.last_mb:.0f} MB")
    if args.profile is not None:
        for name in (f"{args.profile}.open", str(args.profile)):
            print(f"-- {name}")
            pstats.Stats(name).sort_stats("cumulative").print_stats(30)
    median = statistics.median(out.latencies)
    verdict = "meets" if median < TARGET_MS else "MISSES"
    print(f"median {median:.2f} ms {verdict} the {TARGET_MS:g} ms target")
    return 0 if median < TARGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())

"""Latency of ``contact-viewer tune``: a parameter change -> intervals and thresholds re-logged.

In-process, as ``contact-viewer tune`` runs: a synthetic bag (15 s by default) is opened with
``viewer.tune.open_live_tune`` and the CLI's layout (``viewer.layout.TuneLayout``, sent after every
change; ``--no-layout`` leaves it out), its recording going to an .rrd file (default), to
memory, or to a real headless viewer over gRPC; then parameters are stepped up and down
(alpha, beta, delta_min, gamma; smoothing on request) through the command front end
(``cli.tune_commands.TuneCommands``) and each change's latency is taken from the session
model: from the command to the new generation (threshold lines and interval lane on their own
entities) logged, the layout sent and the recording *flushed* to the sink. The atomic save of
the label file that follows each change is timed separately.

    .venv/bin/python benchmarks/bench_tune.py            # 15 s bag, .rrd sink, 60 changes
    .venv/bin/python benchmarks/bench_tune.py --sink viewer --smoothing
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import rerun as rr

from blueprints import paths
from contact_viewer.cli.tune_commands import TuneCommands
from contact_viewer.segments.segment import segment_audio
from contact_viewer.session.settings import SessionSettings
from contact_viewer.synthetic import BagSpec, write_bag
from contact_viewer.viewer.layout import TuneLayout
from contact_viewer.viewer.tune import open_live_tune

TARGET_MS = 100.0


def _summary(name: str, values: list[float]) -> str:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return (f"{name:34s} median {statistics.median(values):7.2f} ms   p90 {p90:7.2f} ms   "
            f"max {max(values):7.2f} ms   (n={len(values)})")


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; returns 0 when the median latency is under ``TARGET_MS``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0, help="bag length, seconds")
    parser.add_argument("--changes", type=int, default=60, help="parameter changes to time")
    parser.add_argument("--sink", choices=["file", "memory", "viewer"], default="file",
                        help="where the recording goes (viewer: a real headless viewer)")
    parser.add_argument("--smoothing", action="store_true",
                        help="also step smoothing_s (a new E(t) entity is logged each new value)")
    parser.add_argument("--no-layout", action="store_true",
                        help="send no layout after the changes (every generation stays visible)")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp_name:
        tmp = Path(tmp_name)
        contacts = tuple((s, s + 2.5) for s in range(3, int(args.duration) - 3, 6))
        truth = write_bag(tmp / "bench_leaf1.bag", BagSpec(duration_s=args.duration,
                                                          contacts=contacts, width=160,
                                                          height=120, fps=10.0))
        rec = rr.RecordingStream(paths.APP_ID, recording_id="tune-bench")
        rec.set_log_time_enabled(False)
        viewer = None
        client = None
        if args.sink == "file":
            rec.save(tmp / "bench.rrd")
        elif args.sink == "memory":
            rec.memory_recording()
        else:
            from contact_viewer.viewer.process import ViewerProcess

            viewer = ViewerProcess(headless=True).start()
            client = viewer.client
            rec.connect_grpc(viewer.url)
        try:
            # A recording kept in memory takes no layout (as in tune without a viewer).
            layout = None if args.no_layout or args.sink == "memory" else TuneLayout("audio")
            started = time.perf_counter()
            live = open_live_tune(truth.path, rec,
                                  settings=SessionSettings(labels_dir=tmp / "labels"), user="bench",
                                  client=client, layout=layout,
                                  on_roles=(lambda roles: layout.send_first(rec, roles))
                                  if layout is not None else None)
            open_s = time.perf_counter() - started
            commands = TuneCommands(live)
            session = live.session
            params = ["alpha_offset", "beta_factor", "delta_min_s", "gamma_squeeze_s"]
            if args.smoothing:
                params.append("smoothing_s")
            for _ in range(3):  # warm-up (first calls allocate, import lazily)
                commands.execute("step alpha_offset +1")
                commands.execute("step alpha_offset -1")
            session.stats.latencies_ms.clear()
            session.stats.save_ms.clear()
            steps = [f"step {params[(i // 2) % len(params)]} {'+1' if i % 2 == 0 else '-1'}"
                        for i in range(args.changes)]
            for command in steps:
                out = commands.execute(command)
                if not out.ok:
                    print(f"refused: {command}: {out.message}", file=sys.stderr)
            latencies = list(session.stats.latencies_ms)
            saves = list(session.stats.save_ms)
            seg_ms = []
            for _ in range(20):
                t = time.perf_counter()
                segment_audio(session.signal, session.sample_rate, params=session.params,
                              label="leaf")
                seg_ms.append((time.perf_counter() - t) * 1e3)
        finally:
            rec.flush(timeout_sec=10.0)
            rec.disconnect()
            if viewer is not None:
                viewer.close()

    print(f"bag: {args.duration:g} s, {session.sample_rate:g} Hz; sink: {args.sink}; layout "
          f"{'not sent' if layout is None else 'sent after each change'}; session opened "
          f"(bag read + logged) in {open_s:.2f} s; {session.generation.number} generations")
    print(_summary("change -> re-logged + flushed", latencies))
    print(_summary("  of which segment_audio", seg_ms))
    print(_summary("atomic save of the label file", saves))
    print(_summary("change -> re-logged + saved", [a + b for a, b in
                                                    zip(latencies, saves, strict=True)]))
    median = statistics.median(latencies)
    verdict = "meets" if median < TARGET_MS else "MISSES"
    print(f"median {median:.2f} ms {verdict} the {TARGET_MS:g} ms target")
    return 0 if median < TARGET_MS else 1


if __name__ == "__main__":
    sys.exit(main())

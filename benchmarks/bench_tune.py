"""Latency of ``contact-viewer tune``: a parameter change -> intervals and thresholds re-logged.

In-process: a synthetic bag (15 s by default) is opened in a :class:`TuneSession` whose
recording goes to an .rrd file (default), to memory, or to a real headless viewer over gRPC;
then parameters are stepped up and down (alpha, beta, delta_min, gamma; smoothing on request)
and each command's latency is taken from the session: from the command to the new intervals,
threshold lines and previous-run lane logged *and flushed* to the sink. The atomic save of the
label file that follows each change is timed separately.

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

from contact_viewer.segments.segment import segment_audio
from contact_viewer.synthetic import BagSpec, write_bag
from contact_viewer.viewer import paths
from contact_viewer.viewer.tune import TuneSession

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
            started = time.perf_counter()
            session = TuneSession(truth.path, rec, labels_dir=tmp / "labels", user="bench",
                                  client=client)
            open_s = time.perf_counter() - started
            params = ["alpha_offset", "beta_factor", "delta_min_s", "gamma_squeeze_s"]
            if args.smoothing:
                params.append("smoothing_s")
            for _ in range(3):  # warm-up (first calls allocate, import lazily)
                session.execute("step alpha_offset +1")
                session.execute("step alpha_offset -1")
            session.stats.latencies_ms.clear()
            session.stats.save_ms.clear()
            commands = [f"step {params[(i // 2) % len(params)]} {'+1' if i % 2 == 0 else '-1'}"
                        for i in range(args.changes)]
            for command in commands:
                out = session.execute(command)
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

    print(f"bag: {args.duration:g} s, {session.sample_rate:g} Hz; sink: {args.sink}; "
          f"session opened (bag read + logged) in {open_s:.2f} s")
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

"""Issue 19's table: long recordings against their targets, one row per figure; exit 1 on a miss.

Usage::

    .venv/bin/python benchmarks/bench_long.py                      # 60 s, 15 min, 60 min
    .venv/bin/python benchmarks/bench_long.py --durations 60 900 --skip-live --repeat 3
    .venv/bin/python benchmarks/bench_long.py --only segment info --json out.json

Per length (``--durations``, seconds; the JPEG 640x480 bags of ``bench_view.bench_bag``, written
once and cached in ``--work``, default ``/tmp/contact-viewer-bench``):

* ``view --save``: ``bench_view.measure_view``: its time over the floor (rosbags raw
  iteration + ``import rerun``; target 2x), its peak RSS and the ``.rrd`` over the bag's size;
* peak RSS (``bench_view.run_child``: the command's own ``ru_maxrss``; target 600 MB at any
  length) and wall time of ``segment`` (label files into a temporary folder), ``dataset``
  (its WAV / JPEG files into a temporary folder, removed after), ``info`` and
  ``evaluate --no-viewer --no-cache`` with the smallest model the CLI takes: a ``features``
  model trained once on six 8 s synthetic probe bags (cached in ``WORK/bench_long_model_v1``);
* unless ``--skip-live``: ``annotate`` and ``tune`` on the 30 min bag (``--live-duration``),
  from ``bench_annotate.measure_live`` / ``bench_tune.measure_live``: ready within 15 s,
  a slider change median <= 100 ms and worst <= 300 ms, an edit <= 50 ms, the process tree
  <= 2 GB (annotate runs as a child process, its start included; tune runs in this process,
  so its ready time has no start and its tree counts this process).

Each figure is the median of ``--repeat`` runs (peak RSS: the largest). Prints the command
line, the machine's load average before and after, and the table; ``--json [PATH]`` writes
the rows. The children run one at a time; on a busy machine the times are noisy (the memory
is not).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_view  # the other benchmarks, by name (scripts beside this one, not a package)

DEFAULT_DURATIONS_S = (60.0, 900.0, 3600.0)
LIVE_DURATION_S = 1800.0
TARGET_RSS_MB = bench_view.TARGET_PEAK_RSS_MB  # 600 MB, every command, any length
TARGET_VIEW_RATIO = bench_view.TARGET_FLOOR_RATIO
TARGET_LIVE: dict[str, tuple[float, str]] = {
    "ready_s": (15.0, "s"), "slider_median_ms": (100.0, "ms"), "slider_max_ms": (300.0, "ms"),
    "edit_ms": (50.0, "ms"), "tree_rss_mb": (2000.0, "MB"),
}
BATCH_COMMANDS = ("segment", "dataset", "info", "evaluate")
MODEL_VERSION = 1


@dataclass
class Row:
    """One figure: what, on which bag, its value, the target (None: shown, not judged)."""

    metric: str
    bag: str
    value: float
    unit: str
    target: float | None = None

    @property
    def ok(self) -> bool:
        return self.target is None or self.value <= self.target


def small_model(work: Path, progress: Callable[[str], None]) -> Path:
    """A ``features`` model trained on six 8 s synthetic probe bags, cached in ``work``."""
    from contact_viewer.synthetic import write_demo_bags

    root = work / f"bench_long_model_v{MODEL_VERSION}"
    model = root / "features"
    if (model / "model.safetensors").is_file():
        return model
    progress(f"training the benchmark's model into {model} ...")
    shutil.rmtree(root, ignore_errors=True)
    write_demo_bags(root / "bags", probe=6, duration_s=8.0, width=96, height=72)
    partial = root / "partial"
    # In a child: training here would hold its memory in this process, where
    # bench_tune.measure_live's process tree is sampled.
    bench_view.run_child([*bench_view.cli_command(), "train", str(root / "bags"), "--kind",
                          "features", "--out", str(partial), "--epochs", "30", "--val", "0.5",
                          "--seed", "0", "--labels-dir", str(root / "labels")])
    partial.rename(model)
    return model


def batch_command(command: str, bag: Path, tmp: Path, model: Path | None) -> list[str]:
    """The CLI arguments of one batch command on ``bag``, writing only under ``tmp``."""
    labels = ["--labels-dir", str(tmp / "labels")]
    if command == "segment":
        return ["segment", str(bag), *labels]
    if command == "dataset":
        return ["dataset", str(bag), "--out", str(tmp / "dataset"), *labels]
    if command == "info":
        return ["info", str(bag)]
    assert command == "evaluate" and model is not None
    return ["evaluate", str(bag), "--model", str(model), "--no-viewer", "--no-cache",
            "--out", str(tmp / "report"), *labels]


def measure_batch(command: str, bag: Path, repeat: int, model: Path | None
                  ) -> tuple[float, float]:
    """(median wall seconds, largest peak RSS MB) of ``repeat`` runs of ``command``."""
    walls, peaks = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="bench-long-", dir=bag.parent) as tmp:
            wall, peak = bench_view.run_child(
                [*bench_view.cli_command(), *batch_command(command, bag, Path(tmp), model)])
        walls.append(wall)
        peaks.append(peak)
    return statistics.median(walls), max(peaks)


def length_name(seconds: float) -> str:
    return f"{seconds / 60:g} min" if seconds >= 60 else f"{seconds:g} s"


def measure_length(work: Path, seconds: float, repeat: int, only: set[str],
                   model: Path | None, progress: Callable[[str], None]) -> list[Row]:
    bag = bench_view.bench_bag(work, "jpeg", "jpeg", duration_s=seconds)
    name = f"{length_name(seconds)} ({bag.stat().st_size / 1e6:.0f} MB)"
    rows: list[Row] = []
    if "view" in only:
        progress(f"{name}: view --save")
        m = bench_view.measure_view(bag, repeat, work=bag.parent)
        rows += [Row("view --save / floor (raw iteration + import rerun)", name, m["ratio"], "x",
                     TARGET_VIEW_RATIO),
                 Row("view --save", name, m["view_s"], "s"),
                 Row("floor (raw iteration + import rerun)", name, m["floor_s"], "s"),
                 Row("view --save peak RSS", name, m["peak_rss_mb"], "MB", TARGET_RSS_MB),
                 Row(".rrd / bag", name, m["rrd_ratio"], "x")]
    for command in BATCH_COMMANDS:
        if command not in only:
            continue
        progress(f"{name}: {command}")
        wall, peak = measure_batch(command, bag, repeat, model)
        rows += [Row(f"{command} peak RSS", name, peak, "MB", TARGET_RSS_MB),
                 Row(command, name, wall, "s")]
    return rows


def measure_live(work: Path, seconds: float, progress: Callable[[str], None]) -> list[Row]:
    """annotate and tune on the ``seconds`` bag (longedit's ``measure_live`` functions)."""
    import bench_annotate  # here: they import selenium and the viewer harness
    import bench_tune

    bag = bench_view.bench_bag(work, "jpeg", "jpeg", duration_s=seconds)
    name = length_name(seconds)
    rows: list[Row] = []
    for command, measure in (("annotate", bench_annotate.measure_live),
                             ("tune", bench_tune.measure_live)):
        progress(f"{name}: {command} (live)")
        figures = measure(bag)
        for key, (target, unit) in TARGET_LIVE.items():
            rows.append(Row(f"{command} {key}", name, float(figures[key]), unit, target))
        if "frames_s" in figures:  # shown, not judged: the frames follow the opened session
            rows.append(Row(f"{command} frames_s", name, float(figures["frames_s"]), "s"))
            rows.append(Row(f"{command} timed_during_frames", name,
                            float(figures["timed_during_frames"]), ""))
    return rows


def table(rows: list[Row]) -> str:
    width = max((len(r.metric) for r in rows), default=10)
    bag_width = max((len(r.bag) for r in rows), default=5)
    lines = [f"{'figure':<{width}}  {'bag':<{bag_width}}  {'value':>10}  {'target':>10}  ok"]
    for r in rows:
        target = f"{r.target:g} {r.unit}" if r.target is not None else ""
        verdict = "" if r.target is None else ("yes" if r.ok else "MISSED")
        value = f"{r.value:.0f}" if r.value >= 100 else f"{r.value:.3g}"
        lines.append(f"{r.metric:<{width}}  {r.bag:<{bag_width}}  {value:>7} {r.unit:<2}"
                     f"  {target:>10}  {verdict}")
    return "\n".join(lines)


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/contact-viewer-bench"),
                        help="where the bags (and the model) are cached")
    parser.add_argument("--durations", type=float, nargs="+", default=DEFAULT_DURATIONS_S,
                        metavar="S", help="bag lengths, seconds (default: 60 900 3600)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per figure (median)")
    parser.add_argument("--only", nargs="+", choices=("view", *BATCH_COMMANDS),
                        default=("view", *BATCH_COMMANDS), help="measure only these")
    parser.add_argument("--skip-live", action="store_true",
                        help="leave out annotate and tune on the 30 min bag")
    parser.add_argument("--live-duration", type=float, default=LIVE_DURATION_S, metavar="S",
                        help="the bag of the live rows, seconds (default 1800)")
    parser.add_argument("--json", nargs="?", const="-", metavar="PATH",
                        help="write the rows as JSON (to stdout, or PATH)")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    print(f"command: {' '.join([sys.executable, *sys.argv])}")
    print(f"machine: {platform.node()}, {os.cpu_count()} CPUs, load average "
          f"{load_average()} (before)")
    only = set(args.only)
    model = small_model(args.work, progress) if "evaluate" in only else None
    rows: list[Row] = []
    for seconds in args.durations:
        rows += measure_length(args.work, seconds, args.repeat, only, model, progress)
    if not args.skip_live:
        rows += measure_live(args.work, args.live_duration, progress)
    print(f"load average {load_average()} (after); medians of {args.repeat} run(s), peak "
          "RSS the largest")
    print(table(rows))
    if args.json:
        text = json.dumps([{**asdict(r), "ok": r.ok} for r in rows], indent=2)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
    missed = [r for r in rows if not r.ok]
    if missed:
        print(f"{len(missed)} figure(s) missed their target", file=sys.stderr)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())

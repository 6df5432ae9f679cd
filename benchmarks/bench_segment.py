"""Speed of ``contact-viewer segment DIR --jobs 2`` over a folder of 300 bags.

Usage::

    .venv/bin/python benchmarks/bench_segment.py [--work DIR] [--bags 300] [--jobs 2]
                                                 [--executor local|dask]
                                                 [--repeat 3] [--json [PATH]]

Generates (once, cached in ``--work``, default ``/tmp/contact-viewer-bench-segment``) 300
synthetic 15 s probe bags: 22.05 kHz mono S16LE audio with AudioInfo, 250 Hz WrenchStamped
force, and a *small* raw rgb8 camera (32x24 at 30 fps, so every camera message is still
there to be skipped but the folder stays ~0.5 GB); classes cycle leaf, twig, trunk and
contacts are drawn per bag as in the demo bags. Frames do not matter for the speed: segment
reads bags without a frame sink, so frames are never decoded.

Then, ``--repeat`` times, runs the whole ``contact-viewer segment BAGS --jobs N`` as a
child process (start, imports and worker spawn included) with a fresh, empty
``--labels-dir`` so that every run writes all 300 label files ("new"), and once more over
the same label files ("unchanged", nothing written). Prints the median and every run, and
bags per minute. ``--executor dask`` runs ``segment --executor dask --workers N`` (a local
Dask cluster of N workers on 127.0.0.1, started and closed by the command, both counted).

Timings on a shared or busy machine are noisy (other processes compete for the CPUs):
compare runs on the same machine only, and look at the spread. The CPU seconds of each run
(user + system of the command and its workers, from ``RUSAGE_CHILDREN``) depend much less
on the load; CPU / jobs is about the wall time the command would take on idle cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

#: Bumped whenever the benchmark bags change, so cached ones are rewritten.
BAG_VERSION = 1
DURATION_S = 15.0
WIDTH, HEIGHT = 32, 24
TARGET_S = 60.0
CLASSES = ("leaf", "twig", "trunk")


def _bag_path(folder: Path, i: int) -> Path:
    return folder / f"bench_probe_{CLASSES[i % 3]}{i:03d}.bag"


def _write_one(args: tuple[str, int]) -> str:
    import numpy as np

    from contact_viewer.synthetic import BagSpec, write_bag
    from contact_viewer.synthetic.demo import demo_contacts

    folder, i = Path(args[0]), args[1]
    path = _bag_path(folder, i)
    tmp = path.with_name("." + path.name)  # complete bags only under their real name
    if tmp.exists():
        tmp.unlink()
    contacts = demo_contacts(DURATION_S, np.random.default_rng([i, 7]))
    write_bag(tmp, BagSpec(label=CLASSES[i % 3], contacts=contacts, duration_s=DURATION_S,
                           seed=i, width=WIDTH, height=HEIGHT))
    tmp.replace(path)
    return str(path)


def ensure_bags(work: Path, n: int, jobs: int) -> Path:
    """The folder of ``n`` cached bags under ``work`` (missing ones are written)."""
    folder = work / f"bags-v{BAG_VERSION}"
    folder.mkdir(parents=True, exist_ok=True)
    missing = [i for i in range(n) if not _bag_path(folder, i).exists()]
    if missing:
        started = time.perf_counter()
        print(f"writing {len(missing)} bags into {folder} ...", file=sys.stderr)
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            list(pool.map(_write_one, [(str(folder), i) for i in missing], chunksize=4))
        print(f"  done in {time.perf_counter() - started:.1f} s", file=sys.stderr)
    extra = [p for p in folder.glob("*.bag") if p not in {_bag_path(folder, i) for i in range(n)}]
    for p in extra:  # a run with more --bags left more bags behind
        p.unlink()
    return folder


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_segment(bags: Path, labels: Path, jobs: int, executor: str = "local"
                 ) -> tuple[float, float, str]:
    """Wall seconds and CPU seconds (the child and its workers, user + system) of one
    ``contact-viewer segment`` child, and its summary line."""
    cmd = [sys.executable, "-m", "contact_viewer", "segment", str(bags), "--jobs", str(jobs),
           "--executor", executor, "--labels-dir", str(labels)]
    cpu0 = _children_cpu_s()
    started = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    cpu = _children_cpu_s() - cpu0
    if proc.returncode != 0:
        raise SystemExit(f"segment failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, cpu, proc.stdout.strip().splitlines()[-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/contact-viewer-bench-segment"))
    parser.add_argument("--bags", type=int, default=300)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--executor", choices=("local", "dask"), default="local")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", nargs="?", const="-", metavar="PATH",
                        help="write the figures as JSON (stdout, or PATH)")
    args = parser.parse_args(argv)

    bags = ensure_bags(args.work, args.bags, max(1, args.jobs))
    for p in bags.glob("*.bag"):  # warm the page cache: the figures are for a warm cache
        p.read_bytes()
    walls: list[float] = []
    cpus: list[float] = []
    summary = ""
    labels = args.work / "labels"
    for _ in range(args.repeat):
        shutil.rmtree(labels, ignore_errors=True)
        wall, cpu, summary = time_segment(bags, labels, args.jobs, args.executor)
        walls.append(wall)
        cpus.append(cpu)
        print(f"  new:       {wall:6.2f} s wall, {cpu:6.2f} s CPU  ({summary})", file=sys.stderr)
    rerun, rerun_cpu, rerun_summary = time_segment(bags, labels, args.jobs, args.executor)
    print(f"  unchanged: {rerun:6.2f} s wall, {rerun_cpu:6.2f} s CPU  ({rerun_summary})",
          file=sys.stderr)
    median = statistics.median(walls)
    cpu_median = statistics.median(cpus)
    figures: dict[str, Any] = {
        "command": f"contact-viewer segment DIR --jobs {args.jobs} --executor "
                   f"{args.executor} --labels-dir EMPTY",
        "executor": args.executor,
        "bags": args.bags, "bag_duration_s": DURATION_S, "frames": f"{WIDTH}x{HEIGHT} rgb8",
        "jobs": args.jobs, "runs_s": [round(w, 2) for w in walls],
        "median_s": round(median, 2), "per_bag_ms": round(1000 * median / args.bags, 1),
        "bags_per_min": round(60 * args.bags / median, 1),
        "cpu_runs_s": [round(c, 2) for c in cpus], "cpu_median_s": round(cpu_median, 2),
        "cpu_per_bag_ms": round(1000 * cpu_median / args.bags, 1),
        "unchanged_rerun_s": round(rerun, 2), "target_s": TARGET_S,
        "cpus": os.cpu_count(), "python": platform.python_version(),
        "load_avg": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }
    ok = "ok" if median <= TARGET_S else "OVER TARGET"
    print(f"segment {args.bags} bags x {DURATION_S:g} s, --jobs {args.jobs} --executor "
          f"{args.executor}: {figures['bags_per_min']} bags a minute, median "
          f"{median:.2f} s over {len(walls)} runs ({', '.join(f'{w:.2f}' for w in walls)}), "
          f"{figures['per_bag_ms']} ms a bag; target {TARGET_S:g} s: {ok}; CPU {cpu_median:.1f} s "
          f"(user + system of the command and its workers; CPU / jobs = "
          f"{cpu_median / max(1, args.jobs):.1f} s is the wall time on idle cores); re-run "
          f"with nothing to write {rerun:.2f} s")
    if args.json:
        text = json.dumps(figures, indent=2)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text + "\n")
    return 0 if median <= TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())

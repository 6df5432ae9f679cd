"""Bags a minute of ``contact-viewer embed`` in this process against a local Dask cluster.

Run::

    .venv/bin/python benchmarks/bench_cluster.py [--bags 4] [--duration 8] [--workers 2]
                                                 [--work DIR]

Writes ``--bags`` generated probe bags (``--duration`` s each, 22.05 kHz mono S16LE in
4096-sample buffers, no AudioInfo) and base-size *random* encoders (AST base, CLAP
HTSAT-base, ViT-B/16: ``bench_model.base_encoders``; no checkpoint is downloadable here,
the timings are the real architectures'), then times the whole command as a child process
(start, imports, encoder loading and, for dask, the cluster's start and close included),
each with a fresh, empty cache:

- ``contact-viewer embed BAGS --ast --clap --vit`` (this process);
- the same with ``--executor dask --workers N`` (a local cluster on 127.0.0.1; each worker
  loads the encoders).

Timings on a shared machine are noisy: compare the two lines of one run only.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bags", type=int, default=4)
    parser.add_argument("--duration", type=float, default=8.0, help="seconds a bag")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", type=Path, default=Path("/tmp/contact-viewer-bench-cluster"))
    args = parser.parse_args(argv)

    import importlib

    # The neighbouring benchmark, as a script beside this one (not a package).
    base_encoders = importlib.import_module("bench_model").base_encoders

    from contact_viewer.synthetic import BagSpec, write_bag

    work = args.work
    encoders = work / "encoders"
    if not (encoders / "vit").exists():
        shutil.rmtree(encoders, ignore_errors=True)
        base_encoders(encoders)
    bags = work / f"bags-{args.bags}x{args.duration:g}"
    if not bags.is_dir():
        bags.mkdir(parents=True)
        for i in range(args.bags):
            label = ("leaf", "twig", "trunk")[i % 3]
            write_bag(bags / f"probe_{label}{i}.bag", BagSpec(
                label=label, seed=i, duration_s=args.duration,
                contacts=((1.0, 3.0), (4.0, args.duration - 1.0)), samples_per_message=4096,
                audio_info=False, width=64, height=48, fps=10.0))
    base = [sys.executable, "-m", "contact_viewer", "embed", str(bags),
            "--ast", str(encoders / "ast"), "--clap", str(encoders / "clap"),
            "--vit", str(encoders / "vit")]
    for name, extra in (("local", []),
                        ("dask", ["--executor", "dask", "--workers", str(args.workers)])):
        cache = work / f"cache-{name}"
        shutil.rmtree(cache, ignore_errors=True)
        started = time.perf_counter()
        proc = subprocess.run([*base, *extra], capture_output=True, text=True, check=False,
                              env={**os.environ, "CONTACT_VIEWER_CACHE": str(cache)})
        wall = time.perf_counter() - started
        if proc.returncode != 0:
            raise SystemExit(f"embed ({name}) failed ({proc.returncode}):\n"
                             f"{proc.stderr[-2000:]}")
        entries = len(list(cache.rglob("*.safetensors")))
        print(f"embed {args.bags} bags x {args.duration:g} s, {name}"
              f"{'' if name == 'local' else f' ({args.workers} workers)'}: {wall:.1f} s, "
              f"{60 * args.bags / wall:.1f} bags a minute, {entries} cache entries "
              f"(cpus {os.cpu_count()}, load {os.getloadavg()[0]:.1f})", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

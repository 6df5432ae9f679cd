"""End-to-end speed of ``contact-viewer BAG --save OUT.rrd`` against the cost of reading the bag.

Usage::

    .venv/bin/python benchmarks/bench_view.py [--work DIR] [--repeat N] [--json [PATH]]
    .venv/bin/python benchmarks/bench_view.py --long            # + 60 s, 15 min, 60 min bags
    .venv/bin/python benchmarks/bench_view.py --durations 60 900 --only-durations

Generates (once, cached in ``--work``, default ``/tmp/contact-viewer-bench``) two 15 s
synthetic bags with 640x480 camera frames at 30 fps, 22.05 kHz mono audio and 250 Hz wrench:
one with raw ``rgb8`` frames (~415 MB) and one with JPEG ``CompressedImage`` frames. Then, each
as the median of ``--repeat`` runs:

* ``rosbags raw iteration``: open the bag with rosbags' ``AnyReader`` and iterate every message,
  no deserialisation: the floor any reader of this bag pays;
* ``view --save``: the whole ``contact-viewer BAG --save OUT.rrd`` as a child process, process
  start and imports included (wall time), and its ratio to the raw iteration;
* ``peak RSS``: the child's peak resident memory (``ru_maxrss`` from ``os.wait4``, read by
  a small wrapper process: see :func:`run_child`);
* ``--help``: wall time of ``contact-viewer --help`` (the cost of starting the CLI), and of
  ``python -c "import rerun"`` (the floor under any command that logs);
* ``segmentation``: ``segment_audio`` on the bag's decoded 15 s of audio (median of 50);
* ``audio reading`` (issue 20): two more 15 s bags with 44.1 kHz stereo float32 audio in
  1024-frame blocks and JPEG frames, one recorded as ``audio_common`` (``uint8[]`` bytes and an
  AudioInfo) and one as ``sounddevice_ros`` (``float32[]`` arrays and an AudioInfo per block):
  ``read_bag`` in this process (audio and force decoded, frames not) and ``view --save``.
  ``--audio-only`` measures only these.

* ``--long`` / ``--durations S ...`` (issue 19): JPEG bags of those lengths, written once
  and cached beside the 15 s ones (``bench_bag(..., duration_s=S)``; the 60 min bag is
  ~4.9 GB and takes minutes to write). Per length, one row each: rosbags raw iteration,
  ``import rerun``, their sum (the floor), ``view --save`` and its ratio to the floor (target
  2x; 1.5x for the 15 s JPEG bag, in the 15 s rows), peak RSS (target 600 MB at any length)
  and the ``.rrd``'s size over the bag's. :func:`measure_view` is the same for one bag, as a
  dict (``benchmarks/bench_long.py`` uses it). ``--only-durations`` skips the 15 s bags.

``rerun-sdk[catalog]`` (the test extra) installs pandas, and pyarrow imports pandas on its
first ``pa.array`` call when it is installed, which a plain install does not pay;
``--hide-pandas`` runs the children with pandas made unimportable, as on such an install.

The page cache is warmed by reading each bag once before timing, so the figures are for a warm
cache. Prints a table with the targets; ``--json`` writes the figures as JSON (to stdout, or to
PATH). Timings on a shared or busy machine are noisy: compare runs on the same machine only.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

#: Bumped whenever the benchmark bags change, so cached ones are rewritten.
BAG_VERSION = 1
DURATION_S = 15.0
WIDTH, HEIGHT = 640, 480
SEGMENTATION_REPEAT = 50

#: name -> (encoding, target for the end-to-end view time in seconds)
BAGS: dict[str, tuple[str, float]] = {"jpeg": ("jpeg", 1.5), "raw": ("rgb8", 4.0)}
#: name -> (recorder, BagSpec fields beyond the recorder's own): 44.1 kHz stereo float32.
AUDIO_BAGS: dict[str, tuple[str, dict[str, Any]]] = {
    "audio_common": ("audio_common", {"sample_rate": 44100, "channels": 2,
                                      "audio_format": "F32LE", "samples_per_message": 1024}),
    "sounddevice_ros": ("sounddevice_ros", {}),
}
TARGET_PEAK_RSS_MB_RAW = 1500.0
#: Issue 19: view --save within this factor of (raw iteration + import rerun) at any length,
#: and the 15 s JPEG bag within TARGET_FLOOR_RATIO_15S; peak RSS within TARGET_PEAK_RSS_MB.
TARGET_FLOOR_RATIO = 2.0
TARGET_FLOOR_RATIO_15S = 1.5
TARGET_PEAK_RSS_MB = 600.0
#: ``--long``: the lengths measured, seconds.
LONG_DURATIONS_S = (60.0, 900.0, 3600.0)
TARGET_HELP_S = 0.5
TARGET_SEGMENTATION_MS = 20.0


@dataclass
class Row:
    """One line of the table."""

    metric: str
    bag: str
    median: float
    low: float
    high: float
    unit: str
    target: str = ""
    ok: bool | None = None


def cli_command() -> list[str]:
    """The installed ``contact-viewer`` script next to this interpreter (as users run it)."""
    script = Path(sys.executable).with_name("contact-viewer")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from contact_viewer.cli import main; "
            "sys.exit(main())"]


def bench_bag(work: Path, name: str, encoding: str, recorder: str = "audio_common",
              audio: dict[str, Any] | None = None, duration_s: float = DURATION_S) -> Path:
    """The cached benchmark bag ``name`` of ``duration_s`` seconds; written (atomically, by
    rename) when missing."""
    # "leaf" in the name gives the bag its class, as in a real data set (no --label warning).
    path = work / f"bench_leaf_{name}_v{BAG_VERSION}_{WIDTH}x{HEIGHT}_{duration_s:g}s.bag"
    if path.is_file():
        return path
    from contact_viewer.synthetic import BagSpec, write_bag

    work.mkdir(parents=True, exist_ok=True)
    partial = work / f".partial-{os.getpid()}-{path.name}"
    partial.unlink(missing_ok=True)
    started = time.perf_counter()
    print(f"writing {path.name} ...", file=sys.stderr, flush=True)
    write_bag(partial, BagSpec.for_recorder(
        recorder, label="leaf", duration_s=duration_s, width=WIDTH, height=HEIGHT,
        image_encoding=encoding, **(audio or {})))  # type: ignore[arg-type]
    partial.rename(path)
    print(f"  {path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - started:.1f} s",
          file=sys.stderr, flush=True)
    return path


def warm_cache(path: Path) -> None:
    """Read ``path`` once (the page cache), and bring this checkout's bytecode up to date."""
    with path.open("rb") as f:
        while f.read(16 << 20):
            pass
    compile_bytecode()


def compile_bytecode() -> None:
    """Write the ``.pyc`` files of ``contact_viewer`` and ``blueprints`` where they are stale
    or missing, so the children import bytecode as an installed package does (pip compiles
    at install), also where PYTHONDONTWRITEBYTECODE is set: there, a checkout's edited
    modules would be compiled again by every child (up to ~0.1 s of a 15 s bag's view)."""
    import compileall

    import blueprints
    import contact_viewer

    for package in (contact_viewer, blueprints):
        compileall.compile_dir(Path(package.__file__ or "").parent, quiet=1)


def raw_iteration_s(path: Path) -> float:
    from rosbags.highlevel import AnyReader

    started = time.perf_counter()
    with AnyReader([path]) as reader:
        n = sum(1 for _ in reader.messages())
    elapsed = time.perf_counter() - started
    if n == 0:
        raise RuntimeError(f"{path}: no messages")
    return elapsed


#: Extra environment of the children (``--hide-pandas`` sets PYTHONPATH).
CHILD_ENV: dict[str, str] = {}


def hide_pandas(work: Path) -> None:
    """Make ``import pandas`` fail in the children (a stub package first on PYTHONPATH)."""
    stub = work / "no-pandas" / "pandas"
    stub.mkdir(parents=True, exist_ok=True)
    (stub / "__init__.py").write_text('raise ImportError("hidden by bench_view --hide-pandas")\n')
    CHILD_ENV["PYTHONPATH"] = os.pathsep.join(
        [str(stub.parent), *filter(None, [os.environ.get("PYTHONPATH")])])


#: Runs the command given after it and prints its exit status, peak RSS (``ru_maxrss``) and
#: wall seconds (the wrapper's own start not included) on its own stdout. A child started
#: straight from the benchmark would report at least the benchmark's own peak: Linux keeps
#: ``ru_maxrss`` across exec, and a vfork'ed child execs in the parent's memory (Python's
#: subprocess vforks), so this small process starts the command and reads its ``wait4``.
_RSS_WRAPPER = """
import os, subprocess, sys, time
started = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
_, status, usage = os.wait4(proc.pid, 0)
print(os.waitstatus_to_exitcode(status), usage.ru_maxrss, time.perf_counter() - started)
"""


def run_child(cmd: list[str]) -> tuple[float, float]:
    """Run ``cmd``; return (wall seconds, the command's own peak RSS in MB). Fails on a bad
    exit."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(CHILD_ENV)
    done = subprocess.run([sys.executable, "-c", _RSS_WRAPPER, *cmd], capture_output=True,
                          text=True, env=env, check=False)
    figures = done.stdout.split()[-3:]
    if done.returncode != 0 or len(figures) != 3:
        raise RuntimeError(f"{' '.join(cmd)} did not run:\n{done.stderr[-2000:]}")
    status, rss, wall = int(figures[0]), int(figures[1]), float(figures[2])
    if status != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {status}:\n{done.stderr[-2000:]}")
    # ru_maxrss: KiB on Linux, bytes on macOS; MB here are 10^6 bytes, as the bag sizes and
    # the process trees' (tests/support/tree_rss.py) are
    return wall, rss * (1 if sys.platform == "darwin" else 1024) / 1e6


def segmentation_ms(path: Path, repeat: int) -> list[float]:
    from contact_viewer.segments.segment import segment_audio
    from contact_viewer.streams.read import read_bag

    data = read_bag(path)  # no frame sink: frames are not decoded
    if data.audio is None:
        raise RuntimeError(f"{path}: no audio")
    y, sr = data.audio.mono, data.audio.sample_rate
    segment_audio(y, sr)  # first call: imports and caches
    out = []
    for _ in range(repeat):
        started = time.perf_counter()
        segment_audio(y, sr)
        out.append((time.perf_counter() - started) * 1e3)
    return out


def read_bag_s(path: Path) -> float:
    """Seconds of ``read_bag`` (audio and force decoded, frames not) in this process."""
    from contact_viewer.streams.read import read_bag

    started = time.perf_counter()
    data = read_bag(path)
    elapsed = time.perf_counter() - started
    if data.audio is None or data.audio.channels != 2:
        raise RuntimeError(f"{path}: no stereo audio read")
    return elapsed


def measure_audio(work: Path, repeat: int, progress: Callable[[str], None]) -> list[Row]:
    """``read_bag`` and ``view --save`` on the 44.1 kHz stereo float32 bags of each recorder."""
    rows: list[Row] = []
    cli = cli_command()
    for name, (recorder, audio) in AUDIO_BAGS.items():
        path = bench_bag(work, f"{name}_44k_stereo_f32", "jpeg", recorder, audio)
        warm_cache(path)
        read_bag_s(path)  # imports and first-call caches
        progress(f"{name}: read_bag x{repeat}")
        reads = [read_bag_s(path) for _ in range(repeat)]
        progress(f"{name}: contact-viewer --save x{repeat}")
        out = work / f"bench_{name}.rrd"
        walls = []
        for _ in range(repeat):
            out.unlink(missing_ok=True)
            walls.append(run_child([*cli, str(path), "--save", str(out)])[0])
        out.unlink(missing_ok=True)
        rows.append(row("read_bag, 44.1 kHz stereo F32", name, reads, "s"))
        rows.append(row("view --save (wall, with start)", name, walls, "s"))
    return rows


def row(metric: str, bag: str, values: list[float], unit: str, target: float | None = None
        ) -> Row:
    med = statistics.median(values)
    r = Row(metric, bag, med, min(values), max(values), unit)
    if target is not None:
        r.target, r.ok = f"< {target:g} {unit}", med < target
    return r


def measure(work: Path, repeat: int, progress: Callable[[str], None]) -> list[Row]:
    rows: list[Row] = []
    cli = cli_command()
    bags = {name: bench_bag(work, name, enc) for name, (enc, _) in BAGS.items()}
    for name, path in bags.items():
        target_s = BAGS[name][1]
        warm_cache(path)
        progress(f"{name}: rosbags raw iteration x{repeat}")
        raw = [raw_iteration_s(path) for _ in range(repeat)]
        progress(f"{name}: contact-viewer --save x{repeat}")
        walls, rss = [], []
        out = work / f"bench_{name}.rrd"
        for _ in range(repeat):
            out.unlink(missing_ok=True)
            wall, peak = run_child([*cli, str(path), "--save", str(out)])
            walls.append(wall)
            rss.append(peak)
        size_mb = out.stat().st_size / 1e6
        out.unlink(missing_ok=True)
        rows.append(row("bag size", name, [path.stat().st_size / 1e6], "MB"))
        rows.append(row("rosbags raw iteration", name, raw, "s"))
        rows.append(row("view --save (wall, with start)", name, walls, "s", target_s))
        ratios = [w / statistics.median(raw) for w in walls]
        rows.append(row("  ratio to raw iteration", name, ratios, "x"))
        rows.append(row("peak RSS of view --save", name, rss, "MB",
                        TARGET_PEAK_RSS_MB_RAW if name == "raw" else None))
        rows.append(row("  .rrd size", name, [size_mb], "MB"))
    progress(f"--help x{repeat}")
    helps = [run_child([*cli, "--help"])[0] for _ in range(repeat)]
    rows.append(row("contact-viewer --help", "-", helps, "s", TARGET_HELP_S))
    imports = [run_child([sys.executable, "-c", "import rerun"])[0] for _ in range(repeat)]
    rows.append(row("  python -c 'import rerun'", "-", imports, "s"))
    progress(f"segmentation x{SEGMENTATION_REPEAT}")
    seg = segmentation_ms(bags["jpeg"], SEGMENTATION_REPEAT)
    rows.append(row(f"segment_audio, {DURATION_S:g} s at 22.05 kHz", "jpeg", seg, "ms",
                    TARGET_SEGMENTATION_MS))
    return rows


def import_rerun_s() -> float:
    """Wall seconds of ``python -c "import rerun"`` in a child (the floor under any logging
    command besides reading the bag)."""
    return run_child([sys.executable, "-c", "import rerun"])[0]


def measure_view(path: Path, repeat: int = 1, work: Path | None = None,
                 target_ratio: float = TARGET_FLOOR_RATIO) -> dict[str, Any]:
    """``contact-viewer BAG --save OUT.rrd`` on one bag against its floor, side by side.

    Each figure is the median of ``repeat`` runs (peak RSS: the largest), the page cache
    warmed first. The .rrd is written in ``work`` (default: beside the bag) and removed.

    Returns:
        ``bag``, ``bag_mb``; ``raw_iteration_s`` (rosbags iterating every message, no
        deserialisation), ``import_rerun_s``, ``floor_s`` (their sum); ``view_s`` (the CLI as
        a child, start and imports included), ``ratio`` (view / floor), ``target_ratio``;
        ``peak_rss_mb`` (the child's ``ru_maxrss``), ``target_rss_mb``; ``rrd_mb``,
        ``rrd_ratio`` (.rrd / bag); ``ok_time``, ``ok_rss``.
    """
    if repeat < 1:
        raise ValueError("repeat must be at least 1")
    out = (work or path.parent) / f".bench-view-{os.getpid()}-{path.stem}.rrd"
    warm_cache(path)
    raw = [raw_iteration_s(path) for _ in range(repeat)]
    imports = [import_rerun_s() for _ in range(repeat)]
    walls, rss = [], []
    try:
        for _ in range(repeat):
            out.unlink(missing_ok=True)
            wall, peak = run_child([*cli_command(), str(path), "--save", str(out)])
            walls.append(wall)
            rss.append(peak)
        rrd_mb = out.stat().st_size / 1e6
    finally:
        out.unlink(missing_ok=True)
    bag_mb = path.stat().st_size / 1e6
    floor = statistics.median(raw) + statistics.median(imports)
    view = statistics.median(walls)
    return {
        "bag": str(path), "bag_mb": bag_mb, "repeat": repeat,
        "raw_iteration_s": statistics.median(raw), "import_rerun_s": statistics.median(imports),
        "floor_s": floor, "view_s": view, "view_runs_s": walls, "ratio": view / floor,
        "target_ratio": target_ratio, "peak_rss_mb": max(rss),
        "target_rss_mb": TARGET_PEAK_RSS_MB, "rrd_mb": rrd_mb, "rrd_ratio": rrd_mb / bag_mb,
        "ok_time": view / floor <= target_ratio, "ok_rss": max(rss) <= TARGET_PEAK_RSS_MB,
    }


def view_rows(label: str, m: dict[str, Any]) -> list[Row]:
    """The table's rows of one :func:`measure_view` result."""
    def one(metric: str, value: float, unit: str, target: str = "",
            ok: bool | None = None) -> Row:
        return Row(metric, label, value, value, value, unit, target, ok)

    return [
        one("bag size", m["bag_mb"], "MB"),
        one("rosbags raw iteration", m["raw_iteration_s"], "s"),
        one("  python -c 'import rerun'", m["import_rerun_s"], "s"),
        one("  floor (raw iteration + import rerun)", m["floor_s"], "s"),
        Row("view --save (wall, with start)", label, m["view_s"], min(m["view_runs_s"]),
            max(m["view_runs_s"]), "s"),
        one("  ratio to the floor", m["ratio"], "x", f"<= {m['target_ratio']:g} x",
            m["ok_time"]),
        one("peak RSS of view --save", m["peak_rss_mb"], "MB",
            f"<= {m['target_rss_mb']:g} MB", m["ok_rss"]),
        one("  .rrd size / bag size", m["rrd_ratio"], "x"),
    ]


def measure_durations(work: Path, durations: list[float], repeat: int,
                      progress: Callable[[str], None]) -> tuple[list[Row], list[dict[str, Any]]]:
    """:func:`measure_view` on the JPEG bag of each length (written once, cached)."""
    rows: list[Row] = []
    found: list[dict[str, Any]] = []
    for seconds in durations:
        path = bench_bag(work, "jpeg", "jpeg", duration_s=seconds)
        progress(f"jpeg {seconds:g} s: raw iteration, import rerun, view --save x{repeat}")
        target = TARGET_FLOOR_RATIO_15S if seconds == DURATION_S else TARGET_FLOOR_RATIO
        m = measure_view(path, repeat, work, target)
        found.append({"duration_s": seconds, **m})
        rows += view_rows(f"jpeg {seconds:g} s", m)
    return rows, found


def table(rows: list[Row], repeat: int) -> str:
    head = ("metric", "bag", "median", "min", "max", "target", "")
    body = [(r.metric, r.bag, f"{r.median:.3f} {r.unit}", f"{r.low:.3f}", f"{r.high:.3f}",
             r.target, "" if r.ok is None else ("ok" if r.ok else "MISSED")) for r in rows]
    widths = [max(len(x[i]) for x in (head, *body)) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
             for line in (head, *body)]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join([f"median of {repeat} runs (segmentation: of {SEGMENTATION_REPEAT}); "
                      f"pandas {'hidden' if CHILD_ENV else 'importable'} in the children; "
                      f"{os.cpu_count()} CPUs, load average "
                      f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}", *lines])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/contact-viewer-bench"),
                        help="folder for the cached bags and outputs")
    parser.add_argument("--repeat", type=int, default=5, help="runs per measure (median)")
    parser.add_argument("--json", nargs="?", const="-", metavar="PATH",
                        help="write the figures as JSON to PATH (stdout without PATH)")
    parser.add_argument("--hide-pandas", action="store_true",
                        help="run the children without pandas (as a plain, non-[catalog] install)")
    parser.add_argument("--audio-only", action="store_true",
                        help="only the audio reading of each recorder (44.1 kHz stereo bags)")
    parser.add_argument("--long", action="store_true",
                        help="also the JPEG bags of 60 s, 15 min and 60 min (issue 19)")
    parser.add_argument("--durations", type=float, nargs="+", metavar="S",
                        help="also the JPEG bags of these lengths, seconds")
    parser.add_argument("--only-durations", action="store_true",
                        help="only the --long / --durations bags")
    args = parser.parse_args(argv)
    durations = list(args.durations or (LONG_DURATIONS_S if args.long else []))
    if args.only_durations and not durations:
        parser.error("--only-durations needs --long or --durations")
    if any(d <= 0 for d in durations):
        parser.error("--durations must be positive seconds")
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    if args.hide_pandas:
        hide_pandas(args.work)

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    rows: list[Row] = []
    lengths: list[dict[str, Any]] = []
    if not args.only_durations:
        rows += [] if args.audio_only else measure(args.work, args.repeat, progress)
        rows += measure_audio(args.work, args.repeat, progress)
    if durations:
        long_rows, lengths = measure_durations(args.work, durations, args.repeat, progress)
        rows += long_rows
    report: dict[str, Any] = {
        "repeat": args.repeat,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "python": platform.python_version(),
        "pandas_hidden": args.hide_pandas,
        "rows": [asdict(r) for r in rows],
        "lengths": lengths,
        "all_targets_met": all(r.ok for r in rows if r.ok is not None),
    }
    if args.json == "-":
        print(json.dumps(report, indent=2))
    else:
        print(table(rows, args.repeat))
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

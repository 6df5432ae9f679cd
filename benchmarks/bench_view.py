"""End-to-end speed of ``contact-viewer BAG --save OUT.rrd`` against the cost of reading the bag.

Usage::

    .venv/bin/python benchmarks/bench_view.py [--work DIR] [--repeat N] [--json [PATH]]

Generates (once, cached in ``--work``, default ``/tmp/contact-viewer-bench``) two 15 s
synthetic bags with 640x480 camera frames at 30 fps, 22.05 kHz mono audio and 250 Hz wrench:
one with raw ``rgb8`` frames (~415 MB) and one with JPEG ``CompressedImage`` frames. Then, each
as the median of ``--repeat`` runs:

* ``rosbags raw iteration``: open the bag with rosbags' ``AnyReader`` and iterate every message,
  no deserialisation: the floor any reader of this bag pays;
* ``view --save``: the whole ``contact-viewer BAG --save OUT.rrd`` as a child process, process
  start and imports included (wall time), and its ratio to the raw iteration;
* ``peak RSS``: the child's peak resident memory (``ru_maxrss`` from ``os.wait4``);
* ``--help``: wall time of ``contact-viewer --help`` (the cost of starting the CLI), and of
  ``python -c "import rerun"`` (the floor under any command that logs);
* ``segmentation``: ``segment_audio`` on the bag's decoded 15 s of audio (median of 50);
* ``audio reading`` (issue 20): two more 15 s bags with 44.1 kHz stereo float32 audio in
  1024-frame blocks and JPEG frames, one recorded as ``audio_common`` (``uint8[]`` bytes and an
  AudioInfo) and one as ``sounddevice_ros`` (``float32[]`` arrays and an AudioInfo per block):
  ``read_bag`` in this process (audio and force decoded, frames not) and ``view --save``.
  ``--audio-only`` measures only these.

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
              audio: dict[str, Any] | None = None) -> Path:
    """The cached benchmark bag ``name``; written (atomically, by rename) when missing."""
    # "leaf" in the name gives the bag its class, as in a real data set (no --label warning).
    path = work / f"bench_leaf_{name}_v{BAG_VERSION}_{WIDTH}x{HEIGHT}_{DURATION_S:g}s.bag"
    if path.is_file():
        return path
    from contact_viewer.synthetic import BagSpec, write_bag

    work.mkdir(parents=True, exist_ok=True)
    partial = work / f".partial-{os.getpid()}-{path.name}"
    partial.unlink(missing_ok=True)
    started = time.perf_counter()
    print(f"writing {path.name} ...", file=sys.stderr, flush=True)
    write_bag(partial, BagSpec.for_recorder(
        recorder, label="leaf", duration_s=DURATION_S, width=WIDTH, height=HEIGHT,
        image_encoding=encoding, **(audio or {})))  # type: ignore[arg-type]
    partial.rename(path)
    print(f"  {path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - started:.1f} s",
          file=sys.stderr, flush=True)
    return path


def warm_cache(path: Path) -> None:
    with path.open("rb") as f:
        while f.read(16 << 20):
            pass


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


def run_child(cmd: list[str]) -> tuple[float, float]:
    """Run ``cmd``; return (wall seconds, peak RSS in MB) of the child. Fails on a bad exit."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(CHILD_ENV)
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    # wait4 on this pid gives the rusage of exactly this child (ru_maxrss: KiB on Linux).
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    proc.returncode = os.waitstatus_to_exitcode(status)
    stderr = proc.stderr.read().decode("utf-8", "replace") if proc.stderr else ""
    if proc.stderr:
        proc.stderr.close()
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{stderr[-2000:]}")
    rss_kib = usage.ru_maxrss * (1 / 1024 if sys.platform == "darwin" else 1)
    return wall, rss_kib / 1024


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
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    if args.hide_pandas:
        hide_pandas(args.work)

    def progress(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    rows = [] if args.audio_only else measure(args.work, args.repeat, progress)
    rows += measure_audio(args.work, args.repeat, progress)
    report: dict[str, Any] = {
        "repeat": args.repeat,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "python": platform.python_version(),
        "pandas_hidden": args.hide_pandas,
        "rows": [asdict(r) for r in rows],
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

"""What the probe -> robot transfer benchmarks share (``window_rule.py``, ``bench_augment.py``):
the demo bags of one seed, the robot bags' reading, scoring a model on them, the command-line
options and the per-seed / mean report. A script beside them, not part of the package: they
load it with ``importlib.import_module("transfer_common")``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.settings import BagSettings
from contact_viewer.streams.options import ReadOptions
from contact_viewer.synthetic import write_demo_bags

#: The robot bags have no AudioInfo: their recorder's format.
ROBOT = BagSettings(read=ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE"))
#: What each run reports, averaged over the seeds.
SCORES = ("macro_f1", "weighted_f1", "binary_f1")

Scores = dict[str, float]


def demo_bags(folder: Path, seed: int, n_probe: int, n_robot: int, duration_s: float
              ) -> tuple[list[Path], list[Path]]:
    """Write one seed's demo bags into ``folder``: (probe bags, robot bags)."""
    truths = write_demo_bags(folder, probe=n_probe, robot=n_robot, seed=seed,
                             duration_s=duration_s, width=64, height=48)
    return ([t.path for t in truths if "_probe_" in t.path.name],
            [t.path for t in truths if "_robot_" in t.path.name])


def robot_scores(model: Path, robot: list[Path], out: Path, **evaluate_options: Any) -> Scores:
    """Evaluate ``model`` on the robot bags (no viewer, no cache); report.json's figures."""
    run = evaluate(robot, EvaluateSettings(model=model, session=ROBOT, out=out, viewer=False,
                                           cache=False, **evaluate_options))
    if run.exit_status:
        raise SystemExit(f"evaluate {model} -> {run.exit_status}: "
                         + "; ".join(f.message for f in run.failures))
    m = json.loads((out / "report.json").read_text())["metrics"]
    return {"macro_f1": m["macro_f1"], "weighted_f1": m["weighted_f1"],
            "binary_f1": m["binary"]["f1"], "windows": m["n"]}


def parser(description: str) -> argparse.ArgumentParser:
    """The options every transfer benchmark takes (seeds, bag counts, duration)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--probe", type=int, default=12, help="probe bags per seed")
    p.add_argument("--robot", type=int, default=6, help="robot bags per seed")
    p.add_argument("--duration", type=float, default=15.0, help="seconds per bag")
    return p


def run_seeds(args: argparse.Namespace, one_seed: Callable[[Path, int], dict[str, Scores]],
              *, width: int = 32, **record: Any) -> None:
    """Run ``one_seed(folder, seed)`` for each seed in a temporary folder (its own cache),
    print each run's scores per seed and their mean, then the means as JSON."""
    per_seed: dict[int, dict[str, Scores]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["CONTACT_VIEWER_CACHE"] = str(Path(tmp) / "cache")
        for seed in args.seeds:
            per_seed[seed] = one_seed(Path(tmp) / f"seed{seed}", seed)
            for name, r in per_seed[seed].items():
                print(f"seed {seed}  {name:<{width}} {_scores_text(r)}  "
                      f"({r['windows']:.0f} windows)", flush=True)
    summary: dict[str, Scores] = {}
    for name in per_seed[args.seeds[0]]:
        summary[name] = {k: round(statistics.mean(per_seed[s][name][k] for s in args.seeds), 4)
                         for k in SCORES}
        print(f"mean  {name:<{width}} {_scores_text(summary[name])}")
    print(json.dumps({"seeds": args.seeds, "probe": args.probe, "robot": args.robot,
                      "duration_s": args.duration, **record, "mean": summary}))


def _scores_text(r: Scores) -> str:
    return (f"macro F1 {r['macro_f1']:.3f}  weighted F1 {r['weighted_f1']:.3f}  "
            f"binary F1 {r['binary_f1']:.3f}")

"""Which window rule to train with: ``majority`` or ``inside`` (the default of ``--window-rule``).

Run::

    .venv/bin/python benchmarks/window_rule.py                 # seeds 0 1 2 (minutes)
    .venv/bin/python benchmarks/window_rule.py --seeds 0 --probe 6 --robot 3

For each seed it writes demo bags with the demo generator (``contact_viewer.synthetic.demo``:
probe bags with AudioInfo, robot-like bags without it, 4 s of each embodiment's noise as its
reference), trains the ``features`` model on the probe bags once per rule
(``commands.train.train``, as ``contact-viewer train PROBE... --kind features --window-rule
RULE --seed SEED``) and evaluates each model on the robot bags under both rules
(``commands.evaluate.evaluate``, as ``contact-viewer evaluate ROBOT... --window-rule RULE``).
Printed: macro F1 (over the classes present, scikit-learn's default), weighted F1 and binary
contact F1 from each ``report.json``, per seed and averaged, and the same as JSON on the last
line. Truth is the automatic segmentation of each bag (no label
files), as a first training run would have it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.segments.windows import WindowRule
from contact_viewer.streams.options import ReadOptions
from contact_viewer.synthetic import write_demo_bags

#: The robot bags have no AudioInfo: their recorder's format.
ROBOT = BagSettings(read=ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE"))
RULES: tuple[WindowRule, ...] = ("majority", "inside")


def one_seed(root: Path, seed: int, n_probe: int, n_robot: int, duration_s: float
             ) -> dict[str, dict[str, float]]:
    folder = root / f"seed{seed}"
    truths = write_demo_bags(folder, probe=n_probe, robot=n_robot, seed=seed,
                             duration_s=duration_s, width=64, height=48)
    probe = [t.path for t in truths if "_probe_" in t.path.name]
    robot = [t.path for t in truths if "_robot_" in t.path.name]
    results: dict[str, dict[str, float]] = {}
    for train_rule in RULES:
        model = folder / f"model_{train_rule}"
        train(probe, TrainSettings(kind="features", out=model, seed=seed, window_rule=train_rule))
        for eval_rule in RULES:
            out = folder / f"report_{train_rule}_{eval_rule}"
            run = evaluate(robot, EvaluateSettings(model=model, session=ROBOT, out=out,
                                                   viewer=False, cache=False,
                                                   window_rule=eval_rule))
            if run.exit_status:
                raise SystemExit(f"evaluate {model} -> {run.exit_status}: "
                                 + "; ".join(f.message for f in run.failures))
            doc = json.loads((out / "report.json").read_text())
            m = doc["metrics"]
            results[f"train {train_rule} / eval {eval_rule}"] = {
                "macro_f1": m["macro_f1"], "weighted_f1": m["weighted_f1"],
                "binary_f1": m["binary"]["f1"], "windows": m["n"]}
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--probe", type=int, default=12, help="probe bags per seed")
    parser.add_argument("--robot", type=int, default=6, help="robot bags per seed")
    parser.add_argument("--duration", type=float, default=15.0, help="seconds per bag")
    args = parser.parse_args()
    per_seed: dict[int, dict[str, dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["CONTACT_VIEWER_CACHE"] = str(Path(tmp) / "cache")
        for seed in args.seeds:
            per_seed[seed] = one_seed(Path(tmp), seed, args.probe, args.robot, args.duration)
            for name, r in per_seed[seed].items():
                print(f"seed {seed}  {name:<32} macro F1 {r['macro_f1']:.3f}  weighted F1 "
                      f"{r['weighted_f1']:.3f}  binary F1 {r['binary_f1']:.3f}  "
                      f"({r['windows']:.0f} windows)", flush=True)
    summary: dict[str, Any] = {}
    for name in per_seed[args.seeds[0]]:
        summary[name] = {k: round(statistics.mean(per_seed[s][name][k] for s in args.seeds), 4)
                         for k in ("macro_f1", "weighted_f1", "binary_f1")}
        print(f"mean  {name:<32} macro F1 {summary[name]['macro_f1']:.3f}  weighted F1 "
              f"{summary[name]['weighted_f1']:.3f}  binary F1 {summary[name]['binary_f1']:.3f}")
    print(json.dumps({"seeds": args.seeds, "probe": args.probe, "robot": args.robot,
                      "duration_s": args.duration, "mean": summary}))


if __name__ == "__main__":
    main()

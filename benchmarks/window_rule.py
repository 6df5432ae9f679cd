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

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# The shared part of the transfer benchmarks, a script beside this one (not a package).
import transfer_common as transfer

from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.segments.windows import WindowRule

RULES: tuple[WindowRule, ...] = ("majority", "inside")


def one_seed(folder: Path, seed: int, n_probe: int, n_robot: int, duration_s: float
             ) -> dict[str, dict[str, float]]:
    probe, robot = transfer.demo_bags(folder, seed, n_probe, n_robot, duration_s)
    results: dict[str, dict[str, float]] = {}
    for train_rule in RULES:
        model = folder / f"model_{train_rule}"
        train(probe, TrainSettings(kind="features", out=model, seed=seed, window_rule=train_rule))
        for eval_rule in RULES:
            results[f"train {train_rule} / eval {eval_rule}"] = transfer.robot_scores(
                model, robot, folder / f"report_{train_rule}_{eval_rule}", window_rule=eval_rule)
    return results


def main() -> None:
    args = transfer.parser(__doc__.splitlines()[0]).parse_args()
    transfer.run_seeds(args, partial(one_seed, n_probe=args.probe, n_robot=args.robot,
                                     duration_s=args.duration))


if __name__ == "__main__":
    main()

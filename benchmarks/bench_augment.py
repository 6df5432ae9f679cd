"""Robot-transfer macro F1 of the ``features`` model trained on probe bags, with and without
the paper's augmentation (``train --augment-noise robo_humming.wav``).

Run::

    .venv/bin/python benchmarks/bench_augment.py                 # seeds 0 1 2 (minutes)
    .venv/bin/python benchmarks/bench_augment.py --seeds 0 --probe 6 --robot 3

For each seed it writes demo bags with the demo generator (``contact_viewer.synthetic.demo``):
hand-held probe bags (probe noise: hiss and mains hum; no motor noise in them) and robot-like
bags (motor whine, generator rumble, louder hiss; 44.1 kHz stereo F32, no AudioInfo), plus
``robo_humming.wav``, a separate recording of the robot's noise without contact. It trains
the ``features`` model on the probe bags only (``commands.train.train``, as
``contact-viewer train PROBE... --kind features --seed SEED``), once as it is and once with
``--augment --augment-noise robo_humming.wav`` (augmentation seed = SEED), and evaluates both
on the robot bags (``commands.evaluate.evaluate``, no denoising, truth from the automatic
segmentation). Printed: macro F1 (over the classes present, scikit-learn's default),
weighted F1 and binary contact F1 per seed and averaged, and the same as JSON on the last
line.
"""

from __future__ import annotations

import importlib
import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.model.augment import AugmentSettings

# The shared part of the transfer benchmarks, a script beside this one (not a package).
transfer = importlib.import_module("transfer_common")


def one_seed(folder: Path, seed: int, n_probe: int, n_robot: int, duration_s: float,
             copies: int) -> dict[str, dict[str, float]]:
    probe, robot = transfer.demo_bags(folder, seed, n_probe, n_robot, duration_s)
    noise = folder / "robo_humming.wav"
    runs: dict[str, AugmentSettings | None] = {
        "no augmentation": None,
        "augmented, robot noise WAV": AugmentSettings(copies=copies, noise=(noise,))}
    results: dict[str, dict[str, float]] = {}
    for name, augment in runs.items():
        tag = "aug" if augment else "plain"
        model = folder / f"model_{tag}"
        train(probe, TrainSettings(kind="features", out=model, seed=seed, augment=augment))
        results[name] = transfer.robot_scores(model, robot, folder / f"report_{tag}")
    return results


def main() -> None:
    parser = transfer.parser(__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=2, help="augmented copies per bag")
    args = parser.parse_args()
    transfer.run_seeds(args, partial(one_seed, n_probe=args.probe, n_robot=args.robot,
                                     duration_s=args.duration, copies=args.copies),
                       width=28, copies=args.copies)


if __name__ == "__main__":
    main()

"""Robot-transfer macro F1 of the ``features`` model trained on probe bags, with and without
the paper's augmentation (``train --augment-noise robo_humming.wav``).

Run::

    .venv/bin/python benchmarks/bench_augment.py                 # seeds 0 1 2 (minutes)
    .venv/bin/python benchmarks/bench_augment.py --seeds 0 --probe 6 --robot 3
    # the README's rows (3-7 minutes each): DB 0, 12, 20; MODE off, reference
    .venv/bin/python benchmarks/bench_augment.py --seeds 0 1 2 3 4 --truth planted \
        --robot-noise-db DB --denoise MODE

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

``--denoise reference`` trains and evaluates with each embodiment's noise reference
(``humming.wav`` for the probe, ``robo_humming.wav`` for the robot, as the demo's config
names them): spectral gating before segmentation, and the features normalised against the
reference; ``off`` (the default) uses none. The noise of each embodiment is printed first
(RMS of the noise WAVs against the contacts' nominal level): the probe recordings have no
motor whine (hiss and mains hum only), the robot's has it.
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# The shared part of the transfer benchmarks, a script beside this one (not a package).
import transfer_common as transfer

from contact_viewer.commands.settings import AnalysisChoice, BagSettings
from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.model.augment import AugmentSettings
from contact_viewer.synthetic.sounds import CONTACT_RMS


def noise_levels(folder: Path) -> dict[str, float]:
    """Per noise WAV (``humming``: the probe's, ``robo_humming``: the robot's): its RMS, the
    contacts' nominal level above it (dB), and the share of its power in the motor whine's
    first five harmonics (180 Hz +-3 %)."""
    import numpy as np
    import soundfile as sf

    contact = float(np.mean(list(CONTACT_RMS.values())))
    out = {}
    for name in ("humming", "robo_humming"):
        y, sr = sf.read(folder / f"{name}.wav", dtype="float32")
        rms = float(np.sqrt(np.mean(np.square(y, dtype=np.float64))))
        f = np.fft.rfftfreq(len(y), 1 / sr)
        power = np.abs(np.fft.rfft(y)) ** 2
        whine = sum(power[(f > k * 180 * 0.97) & (f < k * 180 * 1.03)].sum() for k in range(1, 6))
        out[f"{name}_rms"] = round(rms, 4)
        out[f"contact_over_{name}_db"] = round(float(20 * np.log10(contact / rms)), 1)
        out[f"{name}_whine_share"] = round(float(whine / power.sum()), 3)
    return out


def one_seed(folder: Path, seed: int, n_probe: int, n_robot: int, duration_s: float,
             copies: int, denoise: str, robot_noise_db: float, truth: str
             ) -> dict[str, dict[str, float]]:
    probe, robot = transfer.demo_bags(folder, seed, n_probe, n_robot, duration_s,
                                      robot_noise_db=robot_noise_db,
                                      planted=truth == "planted")
    noise = folder / "robo_humming.wav"
    if seed == transfer_seeds[0]:
        print(f"noise: {noise_levels(folder)}", flush=True)
    refs = {"probe": folder / "humming.wav", "robot": noise} if denoise == "reference" else {}
    analysis = AnalysisChoice(noise_refs=refs)
    session = BagSettings(analysis=analysis)
    robot_session = BagSettings(read=transfer.ROBOT.read, analysis=analysis)
    runs: dict[str, AugmentSettings | None] = {
        "no augmentation": None,
        "augmented, robot noise WAV": AugmentSettings(copies=copies, noise=(noise,))}
    results: dict[str, dict[str, float]] = {}
    for name, augment in runs.items():
        tag = "aug" if augment else "plain"
        model = folder / f"model_{tag}"
        train(probe, TrainSettings(kind="features", out=model, seed=seed, augment=augment,
                                   session=session))
        results[name] = transfer.robot_scores(model, robot, folder / f"report_{tag}",
                                              session=robot_session)
    return results


def main() -> None:
    parser = transfer.parser(__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=2, help="augmented copies per bag")
    parser.add_argument("--denoise", choices=("off", "reference"), default="off",
                        help="off: no noise reference (default); reference: each "
                             "embodiment's noise WAV for denoising and normalisation")
    parser.add_argument("--robot-noise-db", type=float, default=0.0, metavar="DB",
                        help="make the robot's noise this many dB louder in the robot bags "
                             "and robo_humming.wav (default 0: the demo's level, contacts "
                             "~24 dB above it)")
    parser.add_argument("--truth", choices=("segmentation", "planted"), default="segmentation",
                        help="segmentation: each bag's automatic intervals (default); "
                             "planted: label files of the generator's intervals")
    args = parser.parse_args()
    transfer_seeds[:] = args.seeds
    transfer.run_seeds(args, partial(one_seed, n_probe=args.probe, n_robot=args.robot,
                                     duration_s=args.duration, copies=args.copies,
                                     denoise=args.denoise, robot_noise_db=args.robot_noise_db,
                                     truth=args.truth),
                       width=28, copies=args.copies, denoise=args.denoise,
                       robot_noise_db=args.robot_noise_db, truth=args.truth)


#: The seeds of this run (the first one prints the noise levels).
transfer_seeds: list[int] = [0]


if __name__ == "__main__":
    main()

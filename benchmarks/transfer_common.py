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


def demo_bags(folder: Path, seed: int, n_probe: int, n_robot: int, duration_s: float, *,
              robot_noise_db: float = 0.0, planted: bool = False
              ) -> tuple[list[Path], list[Path]]:
    """Write one seed's demo bags into ``folder``: (probe bags, robot bags).

    ``robot_noise_db`` > 0 makes the robot's noise that many dB louder in the robot bags and
    in ``robo_humming.wav`` (:func:`louder_robot_noise`); ``planted`` gives every bag a
    label file holding the planted intervals (``labels import`` of an Audacity track), so
    the truth is what the generator put in, not the segmentation.
    """
    truths = write_demo_bags(folder, probe=n_probe, robot=n_robot, seed=seed,
                             duration_s=duration_s, width=64, height=48)
    if robot_noise_db:
        louder_robot_noise(folder, [t.path for t in truths if "_robot_" in t.path.name],
                           robot_noise_db, seed)
    if planted:
        for t in truths:
            import_planted(t.path, t.label, t.contacts_s, (t.end_ns - t.start_ns) / 1e9)
    return ([t.path for t in truths if "_probe_" in t.path.name],
            [t.path for t in truths if "_robot_" in t.path.name])


def import_planted(bag: Path, label: str, contacts: tuple[tuple[float, float], ...],
                   duration_s: float) -> None:
    """The bag's label file from its planted contacts (and ambient between them), through
    ``labels import`` of an Audacity label track (seconds from the bag's first message)."""
    from contact_viewer.commands.labels_io import import_label_file

    lines, last = [], 0.0
    for start, end in contacts:
        if start > last:
            lines.append(f"{last:.6f}\t{start:.6f}\tambient")
        lines.append(f"{start:.6f}\t{end:.6f}\t{label}")
        last = end
    if duration_s > last:
        lines.append(f"{last:.6f}\t{duration_s:.6f}\tambient")
    track = bag.with_suffix(".planted.txt")
    track.write_text("\n".join(lines) + "\n")
    import_label_file(track, bag)


def louder_robot_noise(folder: Path, bags: list[Path], gain_db: float, seed: int) -> None:
    """Make the robot's noise ``gain_db`` louder: add more of it (the generator's robot noise,
    independent draws per channel, scaled so the noise's power grows by ``gain_db``) to every audio
    message of the robot bags (44.1 kHz F32LE, rewritten with rosbags, every other message
    and time kept) and to ``robo_humming.wav``, its recording without contact."""
    import numpy as np
    import soundfile as sf
    from rosbags.rosbag1 import Reader, Writer

    from contact_viewer.synthetic.sounds import background_noise

    extra = float(np.sqrt(10 ** (gain_db / 10) - 1))
    wav = folder / "robo_humming.wav"
    y, sr = sf.read(wav, dtype="float32")
    rng = np.random.default_rng([seed, 99])
    y = y + extra * background_noise(len(y), sr, embodiment="robot", rng=rng)
    sf.write(wav, np.clip(y, -1, 1), sr, subtype="PCM_16")
    for k, bag in enumerate(bags):
        with Reader(bag) as reader:
            n = sum(c.msgcount for c in reader.connections if c.topic == "/audio")
            first = next(raw for c, _, raw in reader.messages() if c.topic == "/audio")
            per_msg = (len(first) - 4) // 8  # uint32 length + stereo float32 samples
            noise = extra * np.stack([background_noise(
                n * per_msg, 44100, embodiment="robot",
                rng=np.random.default_rng([seed, 99, k + 1, ch])) for ch in (0, 1)], axis=1)
            out = bag.with_suffix(".louder.bag")
            with Writer(out) as writer:
                conns = {c.id: writer.add_connection(
                    c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest,
                    callerid=c.ext.callerid, latching=c.ext.latching)  # type: ignore[union-attr]
                    for c in reader.connections}
                at = 0
                for c, t, raw in reader.messages():
                    if c.topic == "/audio":
                        samples = np.frombuffer(raw[4:], "<f4").reshape(-1, 2).copy()
                        samples += noise[at:at + len(samples)]
                        at += len(samples)
                        raw = raw[:4] + np.clip(samples, -1, 1).astype("<f4").tobytes()
                    writer.write(conns[c.id], t, raw)
        out.replace(bag)


def robot_scores(model: Path, robot: list[Path], out: Path, **evaluate_options: Any) -> Scores:
    """Evaluate ``model`` on the robot bags (no viewer, no cache; ``session`` in
    ``evaluate_options`` replaces :data:`ROBOT`); report.json's figures."""
    options = {"session": ROBOT, **evaluate_options}
    run = evaluate(robot, EvaluateSettings(model=model, out=out, viewer=False, cache=False,
                                           **options))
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
    spread: dict[str, Scores] = {}
    for name in per_seed[args.seeds[0]]:
        summary[name] = {k: round(statistics.mean(per_seed[s][name][k] for s in args.seeds), 4)
                         for k in SCORES}
        spread[name] = {k: round(statistics.stdev(per_seed[s][name][k] for s in args.seeds), 4)
                        if len(args.seeds) > 1 else 0.0 for k in SCORES}
        print(f"mean  {name:<{width}} {_scores_text(summary[name])}  "
              f"(sd macro F1 {spread[name]['macro_f1']:.3f})")
    print(json.dumps({"seeds": args.seeds, "probe": args.probe, "robot": args.robot,
                      "duration_s": args.duration, **record, "mean": summary,
                      "sd": spread}))


def _scores_text(r: Scores) -> str:
    return (f"macro F1 {r['macro_f1']:.3f}  weighted F1 {r['weighted_f1']:.3f}  "
            f"binary F1 {r['binary_f1']:.3f}")

"""A small set of demo bags (hand-held probe and robot) plus the noise reference WAVs."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
import soundfile as sf

from contact_viewer.fsio import atomic_write_text
from contact_viewer.synthetic.bag import write_bag
from contact_viewer.synthetic.sounds import background_noise
from contact_viewer.synthetic.spec import BagSpec, BagTruth, ImageEncoding

__all__ = [
    "DEMO_CLASSES",
    "DEMO_CONFIG",
    "demo_contacts",
    "write_demo_bags",
    "write_demo_config",
    "write_noise_references",
]

#: Classes cycled through by the demo bags, in order.
DEMO_CLASSES: Final = ("leaf", "twig", "trunk")

#: Noise reference file name and sample rate (Hz) per embodiment.
_NOISE_REFS: Final = {"probe": ("humming.wav", 22050), "robot": ("robo_humming.wav", 44100)}

#: The config file :func:`write_demo_bags` writes beside the bags (``--config`` it).
DEMO_CONFIG: Final = "contact-viewer.toml"


def demo_contacts(duration_s: float, rng: np.random.Generator) -> tuple[tuple[float, float], ...]:
    """Random contacts for a bag of ``duration_s`` seconds: 1.2-3 s long, gaps of 1.5-3 s.

    The first contact starts 1.5-3 s into the bag and every contact ends 1 s before its end.
    """
    contacts: list[tuple[float, float]] = []
    t = float(rng.uniform(1.5, 3.0))
    while True:
        length = float(rng.uniform(1.2, 3.0))
        if t + length > duration_s - 1.0:
            break
        contacts.append((round(t, 3), round(t + length, 3)))
        t += length + float(rng.uniform(1.5, 3.0))
    return tuple(contacts)


def write_noise_references(out_dir: Path, *, seed: int = 0, duration_s: float = 5.0) -> list[Path]:
    """Write ``humming.wav`` (probe, 22050 Hz) and ``robo_humming.wav`` (robot, 44100 Hz).

    Each is ``duration_s`` seconds of the embodiment's pure background noise, mono 16-bit PCM.
    Existing files are replaced.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    embodiments: tuple[Literal["probe", "robot"], ...] = ("probe", "robot")
    for i, embodiment in enumerate(embodiments):
        name, sr = _NOISE_REFS[embodiment]
        rng = np.random.default_rng([seed, 100 + i])
        noise = background_noise(round(duration_s * sr), sr, embodiment=embodiment, rng=rng)
        sf.write(out_dir / name, noise, sr, subtype="PCM_16")
        paths.append(out_dir / name)
    return paths


def write_demo_config(out_dir: Path) -> Path:
    """Write ``contact-viewer.toml`` naming the two noise references per embodiment.

    With it (``--config OUT_DIR/contact-viewer.toml``) probe bags are denoised against
    ``humming.wav`` and robot bags against ``robo_humming.wav`` (the robot's motor noise
    recorded alone), both relative to the config file. Replaces an existing file.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / DEMO_CONFIG
    lines = ["# The demo's noise references: each embodiment's noise recorded without contact.",
             "# Bags are denoised against their embodiment's reference (spectral gating).",
             "[denoise]"]
    lines += [f'{embodiment} = "{name}"' for embodiment, (name, _) in _NOISE_REFS.items()]
    return atomic_write_text(path, "\n".join(lines) + "\n")


def write_demo_bags(
    out_dir: Path,
    *,
    probe: int = 1,
    robot: int = 0,
    seed: int = 0,
    duration_s: float = 15.0,
    width: int = 320,
    height: int = 240,
    image_encoding: ImageEncoding = "rgb8",
    overwrite: bool = False,
) -> list[BagTruth]:
    """Write ``probe`` hand-held and ``robot`` robot bags, the noise references and a config.

    Classes cycle leaf, twig, trunk; files are named ``demo_probe_leaf1.bag``,
    ``demo_probe_twig1.bag``, ..., ``demo_robot_trunk2.bag`` (the class in the name, as the
    authors' tools expect). Probe bags: 22050 Hz mono S16LE with AudioInfo. Robot bags:
    44100 Hz stereo F32LE, robot noise, bursty receive times, no AudioInfo. Contacts are
    drawn at random (seeded) per bag. The noise references (:func:`write_noise_references`)
    and ``contact-viewer.toml`` naming them (:func:`write_demo_config`) go beside the bags.

    Args:
        out_dir: folder to write into (created if missing).
        probe: number of hand-held probe bags.
        robot: number of robot bags.
        seed: base seed; bag i uses seed + i.
        duration_s: length of each bag in seconds.
        width: camera frame width in pixels.
        height: camera frame height in pixels.
        image_encoding: ``"rgb8"`` (raw) or ``"jpeg"`` etc., see :class:`BagSpec`.
        overwrite: replace existing bags of the same name (else FileExistsError).

    Returns:
        The truth of every bag, probe bags first.
    """
    out_dir = Path(out_dir)
    plan: list[tuple[Path, str, int, str]] = []  # path, embodiment, seed, label
    for embodiment, count in (("probe", probe), ("robot", robot)):
        for i in range(count):
            label = DEMO_CLASSES[i % len(DEMO_CLASSES)]
            number = i // len(DEMO_CLASSES) + 1
            path = out_dir / f"demo_{embodiment}_{label}{number}.bag"
            plan.append((path, embodiment, seed + len(plan), label))
    existing = [p for p, *_ in plan if p.exists()]
    if existing and not overwrite:
        msg = f"{existing[0]} exists already (pass overwrite=True to replace the demo bags)"
        raise FileExistsError(msg)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_noise_references(out_dir, seed=seed)
    write_demo_config(out_dir)
    truths: list[BagTruth] = []
    for path, embodiment, bag_seed, label in plan:
        if path.exists():
            path.unlink()
        rng = np.random.default_rng([bag_seed, 7])
        common: dict[str, Any] = {
            "label": label,
            "contacts": demo_contacts(duration_s, rng),
            "duration_s": duration_s,
            "seed": bag_seed,
            "width": width,
            "height": height,
            "image_encoding": image_encoding,
        }
        if embodiment == "probe":
            spec = BagSpec(embodiment="probe", **common)
        else:
            spec = BagSpec(
                embodiment="robot",
                sample_rate=44100,
                channels=2,
                audio_format="F32LE",
                audio_info=False,
                bursty=True,
                **common,
            )
        truths.append(write_bag(path, spec))
    return truths

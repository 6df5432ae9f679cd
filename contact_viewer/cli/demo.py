"""``contact-viewer demo``: write a synthetic probe bag and open it.

``contact-viewer demo --model-demo`` runs the model pass end to end instead: it writes six
probe bags and three robot-like bags, trains the ``features`` model on the probe bags
(``contact-viewer train``) and evaluates it on the robot bags (``contact-viewer evaluate``),
which opens each robot bag with its predictions beside a summary recording. Nothing is
downloaded; the commands it runs are printed so they can be rerun by hand.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from contact_viewer.cli import common, view

NAMES = ("demo",)


def register(sub: Any) -> None:
    p = sub.add_parser("demo", help="write a synthetic probe bag and open it",
                       description="Write a seeded synthetic probe bag (AudioData S16LE + "
                                   "AudioInfo, raw rgb8 camera at 30 Hz, WrenchStamped at "
                                   "250 Hz, two prods of one class) and open it like "
                                   "`contact-viewer BAG`.")
    p.add_argument("--out", type=Path, default=Path("contact-viewer-demo"),
                   help="folder for the demo bag (default ./contact-viewer-demo)")
    p.add_argument("--label", choices=["leaf", "twig", "trunk"], default="leaf",
                   help="class of the demo prods (default leaf)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--model-demo", action="store_true",
                   help="the model pass end to end: write 6 probe and 3 robot bags into "
                        "OUT/model-demo, train the features model on the probe bags, evaluate "
                        "it on the robot bags and open them with their predictions")
    p.add_argument("--no-viewer", action="store_true",
                   help="with --model-demo: print the evaluation only, open no recording")
    p.add_argument("--config", type=Path, default=None,
                   help="with --model-demo: a config file for training and evaluation, e.g. "
                        "OUT/model-demo/contact-viewer.toml (written with the bags): each bag "
                        "denoised against its embodiment's noise reference")
    view.add_output_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.model_demo:
        return run_model_demo(args)
    from contact_viewer.synthetic import BagSpec, write_bag

    args.out.mkdir(parents=True, exist_ok=True)
    bag = args.out / f"demo_probe_{args.label}1.bag"
    if not bag.exists():
        truth = write_bag(bag, BagSpec(label=args.label, seed=args.seed, width=320, height=240))
        print(f"wrote {truth.path} (contacts at "
              + ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in truth.contacts_s) + ")")
    # The demo takes every reading / segmentation option at its default.
    for name in ("config", "audio_topic", "image_topic", "wrench_topic", "audio_rate",
                 "audio_channels", "audio_format", "clock", "preset", "noise_ref"):
        setattr(args, name, None)
    args.no_denoise = False
    args.labels_dir = None
    for name in common.PARAM_FLAGS:
        setattr(args, name, None)
    args.label = None
    return view.view_bags([bag], args)


#: Robot demo bags have no AudioInfo: what the reader must be told about their audio.
ROBOT_AUDIO = ["--audio-rate", "44100", "--audio-channels", "2", "--audio-format", "F32LE"]
MODEL_DEMO_BAGS = {"probe": 6, "robot": 3}


def run_model_demo(args: argparse.Namespace) -> int:
    """Write the demo bags (once), train on the probe bags, evaluate on the robot bags."""
    import shlex

    from contact_viewer.cli import build_parser
    from contact_viewer.cli.common import run_guarded
    from contact_viewer.model.base import require_model_extra
    from contact_viewer.synthetic import write_demo_bags
    from contact_viewer.synthetic.demo import DEMO_CONFIG

    require_model_extra("training")  # before writing any bag
    folder = args.out / "model-demo"
    probe = [folder / f"demo_probe_{c}{n}.bag" for n in (1, 2) for c in ("leaf", "twig", "trunk")]
    robot = [folder / f"demo_robot_{c}1.bag" for c in ("leaf", "twig", "trunk")]
    if not all(p.exists() for p in probe + robot):
        truths = write_demo_bags(folder, probe=MODEL_DEMO_BAGS["probe"],
                                 robot=MODEL_DEMO_BAGS["robot"], seed=args.seed, width=160,
                                 height=120, overwrite=True)
        print(f"wrote {len(truths)} demo bags into {folder}, with the noise references and "
              f"{folder / DEMO_CONFIG} (rerun with --config to denoise against them)")
    config = ["--config", str(args.config)] if args.config is not None else []
    model_dir = folder / "model"
    output: list[str] = []
    if args.no_viewer:
        output = ["--no-viewer"]
    elif args.save is not None:
        output = ["--save", str(args.save)]
    elif args.serve:
        output = ["--serve", "--bind", args.bind, "--port", str(args.port), "--web-port",
                  str(args.web_port)]
    elif args.connect:
        output = ["--connect", args.connect]
    if args.raw_images:
        output.append("--raw-images")
    steps = [
        ["train", *map(str, probe), "--kind", "features", "--out", str(model_dir), "--seed",
         str(args.seed), *config],
        ["evaluate", *map(str, robot), "--model", str(model_dir), *ROBOT_AUDIO, "--out",
         str(folder / "report"), "--blueprint", args.blueprint, *config, *output],
    ]
    parser = build_parser()
    for argv in steps:
        print("$ contact-viewer " + shlex.join(argv), flush=True)
        step = parser.parse_args(argv)
        step.debug = args.debug
        status = run_guarded(step.func, step)
        if status:
            return status
    return 0

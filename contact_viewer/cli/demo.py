"""``contact-viewer demo``: write a synthetic probe bag and open it; ``--model-demo``: the
model pass end to end (``commands.demo.demo`` / ``model_demo``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("demo",)


def register(sub: common.Subcommands) -> None:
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
    p.add_argument("--recorder", choices=["audio_common", "sounddevice_ros"],
                   default="audio_common",
                   help="how the bag records its audio: audio_common (default: 22050 Hz mono "
                        "S16LE AudioData + one AudioInfo) or sounddevice_ros (as the paper's "
                        "lab records: 44.1 kHz stereo float32 blocks of 1024 frames, an "
                        "AudioInfo with every block)")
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
    common.add_output_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from contact_viewer.commands.demo import DemoSettings, ModelDemoSettings, demo, model_demo

    output = common.viewer_output(args)
    progress = common.progress(args)
    if args.model_demo:
        run = model_demo(ModelDemoSettings(out=args.out, seed=args.seed, config=args.config,
                                           viewer=not args.no_viewer, output=output), progress)
        common.print_recordings(run.evaluation.recordings)
        return run.exit_status
    result = demo(DemoSettings(out=args.out, label=args.label, seed=args.seed, output=output,
                               recorder=args.recorder), progress)
    common.print_recordings(result.recordings)
    return result.exit_status

"""``contact-viewer demo``: write a synthetic probe bag and open it."""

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
    view.add_output_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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

"""Write a set of synthetic demo bags (probe and robot) plus the noise reference WAVs.

Recipes::

    # one hand-held probe bag per class (leaf, twig, trunk) and one robot bag, 320x240 raw
    python examples/make_demo_bags.py demo_bags --probe 3 --robot 1

    # full-size JPEG camera, 30 s bags, replacing what is there
    python examples/make_demo_bags.py demo_bags --jpeg --size 640x480 --duration 30 --force

The class is in each file name (``demo_probe_twig1.bag``), as the viewer expects.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from contact_viewer.synthetic import write_demo_bags


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        msg = f"size {text!r} must look like 320x240"
        raise argparse.ArgumentTypeError(msg) from None
    return width, height


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path, help="folder to write the bags into")
    parser.add_argument("--probe", type=int, default=3, help="hand-held probe bags (default 3)")
    parser.add_argument("--robot", type=int, default=1, help="robot bags (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="base random seed")
    parser.add_argument(
        "--duration", type=float, default=15.0, help="bag length in seconds (default 15)"
    )
    parser.add_argument(
        "--size", type=_size, default=(320, 240), help="camera WIDTHxHEIGHT (default 320x240)"
    )
    camera = parser.add_mutually_exclusive_group()
    camera.add_argument(
        "--raw", action="store_const", dest="encoding", const="rgb8", help="raw rgb8 (default)"
    )
    camera.add_argument(
        "--jpeg", action="store_const", dest="encoding", const="jpeg", help="CompressedImage"
    )
    parser.add_argument("--force", action="store_true", help="replace existing bags")
    parser.set_defaults(encoding="rgb8")
    args = parser.parse_args(argv)

    width, height = args.size
    try:
        truths = write_demo_bags(
            args.out_dir,
            probe=args.probe,
            robot=args.robot,
            seed=args.seed,
            duration_s=args.duration,
            width=width,
            height=height,
            image_encoding=args.encoding,
            overwrite=args.force,
        )
    except (FileExistsError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for truth in truths:
        spans = ", ".join(f"{s:.2f}-{e:.2f}" for s, e in truth.contacts_s)
        print(f"{truth.path}  {truth.label}  contacts (s): {spans}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``contact-viewer segment BAG...``: the automatic contact / non-contact intervals."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from contact_viewer.cli import common

NAMES = ("segment",)


def register(sub: Any) -> None:
    p = sub.add_parser("segment", help="segment bags into contact / non-contact intervals",
                       description="Run the paper's segmentation on each bag's audio. Times "
                                   "are seconds from the bag's first message.")
    p.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    p.add_argument("--json", action="store_true", help="print JSON")
    common.add_read_options(p)
    common.add_analysis_options(p)
    common.add_debug(p)
    p.set_defaults(func=run)


def segment_document(bag: Path, args: argparse.Namespace, config: Any) -> dict[str, Any]:
    """``{"bag", "label", "preset", "params", "thresholds", "segments", "warnings"}`` of one bag."""
    from contact_viewer.analysis import analyze
    from contact_viewer.streams.read import read_bag

    settings = common.analysis_settings(args, config, bag)
    data = read_bag(bag, common.read_options(args, config))
    analysis = analyze(data, settings)
    seg = analysis.segmentation
    return {
        "bag": str(bag),
        "label": analysis.label,
        "preset": settings.preset,
        "params": settings.params.to_dict(),
        "thresholds": None if seg is None else {
            "f_noise": seg.f_noise, "f_signal": seg.f_signal, "t_contact": seg.t_contact,
            "t_non_contact": seg.t_non_contact, "contrast_ok": seg.contrast_ok},
        "segments": [{k: v for k, v in s.to_dict().items() if k != "source"}
                     for s in analysis.segments],
        "warnings": data.warnings + analysis.warnings,
    }


def run(args: argparse.Namespace) -> int:
    config = common.load_app_config(args)
    docs: list[dict[str, Any]] = []

    def one(bag: Path) -> None:
        doc = segment_document(bag, args, config)
        docs.append(doc)
        if not args.json:
            for w in doc["warnings"]:
                common.warn(w)
            print(f"{bag} ({doc['label']}):")
            for s in doc["segments"]:
                kind = "contact    " if s["contact"] else "non-contact"
                print(f"  {kind} {s['start_s']:8.3f} - {s['end_s']:8.3f} s  {s['label']}")

    status = common.for_each_bag(args.bags, args, one)
    if args.json and docs:
        print(json.dumps(docs[0] if len(args.bags) == 1 else docs, indent=2))
    return status

"""``contact-viewer labels export|import``: label files to and from other tools' formats.

``export`` writes the intervals of bags (their label file, or the automatic intervals when
a bag has none yet) or of label files as CSV, TSV, JSON, an Audacity label track or a Praat
TextGrid. ``import`` reads such a file back into a bag's label file: the imported intervals
replace the file's intervals, become ``source="manual"`` and the import is recorded in its
history (so ``contact-viewer segment`` keeps them).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from contact_viewer.cli import common
from contact_viewer.fsio import atomic_write_text
from contact_viewer.units import NS_PER_S

NAMES = ("labels",)

#: File suffix written per export format.
EXPORT_SUFFIXES = {"csv": ".csv", "tsv": ".tsv", "json": ".intervals.json",
                   "audacity": ".txt", "textgrid": ".TextGrid"}


#: The formats of labels.formats.FORMATS, named here so ``--help`` needs no numpy import
#: (tests/cli/test_startup.py checks the two agree).
FORMATS = tuple(EXPORT_SUFFIXES)


def register(sub: Any) -> None:
    p = sub.add_parser("labels", help="export label files to, or import them from, other "
                                      "tools' formats",
                       description="Export intervals to CSV, TSV, JSON, Audacity label tracks "
                                   "or Praat TextGrids, and import them back into a bag's "
                                   "label file. Times are seconds from the bag's first "
                                   "message.")
    p.set_defaults(func=lambda _args: (p.print_help(), 2)[1])
    actions = p.add_subparsers(dest="labels_command", metavar="ACTION")

    ex = actions.add_parser(
        "export", help="write intervals in another tool's format",
        description="Write the intervals of each bag (its label file, else the automatic "
                    "intervals) or label file (BAG.contact.json). Without --out one input "
                    "goes to stdout; --out DIR writes DIR/NAME<suffix> per input (suffixes: "
                    + ", ".join(f"{k} {v}" for k, v in EXPORT_SUFFIXES.items())
                    + "); --out FILE takes one input.")
    ex.add_argument("inputs", nargs="+", type=Path, metavar="BAG_OR_LABELFILE")
    ex.add_argument("--format", "-f", choices=FORMATS,
                    help="output format (default: from the --out file's suffix)")
    ex.add_argument("--out", "-o", metavar="DIR|FILE",
                    help="output folder (several inputs, an existing folder, or a name "
                         "ending in /) or file")
    common.add_read_options(ex)
    common.add_analysis_options(ex)
    common.add_debug(ex)
    ex.set_defaults(func=run_export)

    im = actions.add_parser(
        "import", help="read intervals into a bag's label file",
        description="Replace the intervals of BAG's label file by those in FILE (all become "
                    "manual; the import is recorded in the history). A missing label file "
                    "is created from the bag's fingerprint and class; a corrupt one, or one "
                    "of another bag, is refused. The write is atomic and the previous "
                    "version is kept as .bak.")
    im.add_argument("file", type=Path, metavar="FILE")
    im.add_argument("--bag", type=Path, required=True, help="the bag the intervals belong to")
    im.add_argument("--format", "-f", choices=FORMATS,
                    help="format of FILE (default: from its suffix: .csv, .tsv, .json, "
                         ".txt = Audacity, .textgrid)")
    im.add_argument("--label", help="the bag's class for a new label file, and for intervals "
                    "labelled 'contact' or left empty (default: the label file's, else from "
                    "the bag's file name)")
    im.add_argument("--labels-dir", type=Path, help="folder of label files (default: beside "
                    "the bag, or ~/.local/share/contact-viewer/labels)")
    im.add_argument("--preset", help="preset recorded in a new label file (default paper)")
    im.add_argument("--config", type=Path, help="TOML config file (its segmentation preset "
                    "and parameters are recorded in a new label file)")
    common.add_debug(im)
    im.set_defaults(func=run_import)


# -- export -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Exportable:
    """Intervals ready for export.

    Attributes:
        name: base name of the output (the bag's name without suffix).
        segments: the intervals, seconds from the bag's first message.
        duration_s: the recording's length, seconds, when known (TextGrid's end).
        origin: where the intervals came from, for the message on stderr.
    """

    name: str
    segments: tuple[Any, ...]
    duration_s: float | None
    origin: str


def _is_label_file(path: Path) -> bool:
    from contact_viewer.labels.store import LABEL_SUFFIX

    return path.is_file() and (path.name.endswith(LABEL_SUFFIX) or path.suffix == ".json")


def bag_span_s(bag: Path) -> float | None:
    """Seconds from the bag's first to its last message, from its index (None if unknown)."""
    from contact_viewer.bag.open import open_bag
    from contact_viewer.errors import BagError

    try:
        with open_bag(bag) as opened:
            reader: Any = opened.reader
            return (int(reader.end_time) - int(reader.start_time)) / NS_PER_S
    except BagError:
        return None


def _exportable(path: Path, args: argparse.Namespace, config: Any) -> Exportable:
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.labels.store import LABEL_SUFFIX, label_name, load_labels
    from contact_viewer.session.label_file import read_bag_labels

    if _is_label_file(path):
        doc = load_labels(path, expected_fingerprint=None)
        assert doc is not None  # the file exists
        name = path.name.removesuffix(LABEL_SUFFIX).removesuffix(".json")
        return Exportable(name, doc.segments, None, str(path))
    check_path(path)
    name = label_name(path).removesuffix(LABEL_SUFFIX)
    label_file, doc = read_bag_labels(path, fingerprint(path), args.labels_dir)
    if doc is not None:
        return Exportable(name, doc.segments, bag_span_s(path), str(label_file))
    from contact_viewer.session.analysis import analyze
    from contact_viewer.streams.read import read_bag

    data = read_bag(path, common.read_options(args, config))
    analysis = analyze(data, common.analysis_settings(args, config, path))
    for w in data.warnings + analysis.warnings:
        common.warn(w)
    return Exportable(name, analysis.segments, data.duration_s,
                      "automatic intervals (the bag has no label file yet)")


def run_export(args: argparse.Namespace) -> int:
    from contact_viewer.errors import ConfigError
    from contact_viewer.labels.formats import export_labels, format_from_path

    out = Path(args.out) if args.out is not None else None
    to_dir = out is not None and (out.is_dir() or len(args.inputs) > 1
                                  or args.out.endswith(("/", os.sep)))
    if out is None and len(args.inputs) > 1:
        raise ConfigError("several inputs need --out DIR (one file each)")
    fmt = args.format
    if fmt is None:
        if out is None or to_dir:
            raise ConfigError("name the format with --format (csv, tsv, json, audacity, "
                              "textgrid)")
        fmt = format_from_path(out)
    config = common.load_app_config(args)

    def one(path: Path) -> None:
        item = _exportable(path, args, config)
        text = export_labels(item.segments, fmt, duration_s=_duration(item))
        if out is None:
            sys.stdout.write(text)
            return
        target = out / (item.name + EXPORT_SUFFIXES[fmt]) if to_dir else out
        atomic_write_text(target, text)
        print(f"{path}: {len(item.segments)} intervals from {item.origin} -> {target}",
              file=sys.stderr)

    return common.for_each_bag(list(args.inputs), args, one)


def _duration(item: Exportable) -> float | None:
    """The recording's length, never shorter than the intervals (export refuses that)."""
    if item.duration_s is None:
        return None
    last = item.segments[-1].end_s if item.segments else 0.0
    return max(item.duration_s, last)


# -- import -------------------------------------------------------------------------------------

def run_import(args: argparse.Namespace) -> int:
    from contact_viewer import __version__
    from contact_viewer.bag.fingerprint import fingerprint
    from contact_viewer.bag.open import check_path
    from contact_viewer.errors import LabelFileError
    from contact_viewer.labels.formats import format_from_path, import_labels
    from contact_viewer.labels.schema import Edit, LabelFile, utc_now
    from contact_viewer.labels.store import save_labels
    from contact_viewer.segments.classes import class_from_filename
    from contact_viewer.segments.params import ALGORITHM_VERSION, preset
    from contact_viewer.session.label_file import current_user, read_bag_labels

    fmt = args.format or format_from_path(args.file)
    bag: Path = args.bag
    check_path(bag)
    fp = fingerprint(bag)
    # Raises LabelFileError for a corrupt, newer or foreign file: nothing is written.
    label_file, doc = read_bag_labels(bag, fp, args.labels_dir)
    bag_label = args.label or (doc.label if doc is not None else None) or \
        class_from_filename(bag) or "unknown"
    try:
        raw = args.file.read_bytes()
    except FileNotFoundError:
        raise LabelFileError("no such file", path=args.file) from None
    except OSError as err:
        raise LabelFileError(f"cannot be read: {err.strerror or err}", path=args.file) from err
    # Bytes: UTF-8, or UTF-16 as Praat saves a TextGrid with non-ASCII text.
    skipped: list[str] = []
    segments = import_labels(raw, fmt, bag_label=bag_label, path=args.file, warnings=skipped)
    for message in skipped:
        common.warn(message)

    span = bag_span_s(bag)
    if span is not None and segments and segments[-1].end_s > span + 0.5:
        common.warn(f"{args.file}: the last interval ends at {segments[-1].end_s:.3f} s, "
                    f"after the bag's end ({span:.3f} s): is it the right bag?")
    now = utc_now()
    user = current_user()
    edit = Edit("import", {"file": args.file.name, "format": fmt, "intervals": len(segments),
                           "replaced": 0 if doc is None else len(doc.segments)}, user, now)
    if doc is None:
        config = common.load_app_config(args)
        params = preset(args.preset) if args.preset else config.params
        new = LabelFile(
            bag_name=bag.name, fingerprint=fp.to_dict(), label=bag_label,
            preset=args.preset or config.preset, params=params.to_dict(),
            algorithm_version=ALGORITHM_VERSION, segments=segments, history=(edit,),
            created_by=f"{user} (contact-viewer {__version__})", created_at=now,
            updated_at=now)
    else:
        new = doc.replace(segments=segments, history=(*doc.history, edit), updated_at=now,
                          label=args.label or doc.label)
    save_labels(label_file, new)
    print(f"{bag}: {len(segments)} intervals from {args.file} ({fmt}) -> {label_file}"
          + ("" if doc is None else f" (previous version kept as {label_file.name}.bak)"))
    return 0

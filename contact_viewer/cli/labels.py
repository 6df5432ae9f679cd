"""``contact-viewer labels export|import|apply-params``: label files to and from other tools'
formats (``commands.labels_io.export_label_files`` / ``import_label_file``), and one bag's
parameters carried to the other bags of its embodiment (``commands.params``)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from contact_viewer.cli import common

NAMES = ("labels",)

#: File suffix written per export format (``commands.labels_io.EXPORT_SUFFIXES``, written
#: out so that ``--help`` imports no numpy; tests/cli/test_startup.py checks the two agree).
EXPORT_SUFFIXES = {"csv": ".csv", "tsv": ".tsv", "json": ".intervals.json",
                   "audacity": ".txt", "textgrid": ".TextGrid"}


#: The formats of labels.formats.FORMATS, named here so ``--help`` needs no numpy import
#: (tests/cli/test_startup.py checks the two agree).
FORMATS = tuple(EXPORT_SUFFIXES)


def register(sub: common.Subcommands) -> None:
    p = sub.add_parser("labels", help="export label files to, or import them from, other "
                                      "tools' formats",
                       description="Export intervals to CSV, TSV, JSON, Audacity label tracks "
                                   "or Praat TextGrids, and import them back into a bag's "
                                   "label file. Times are seconds from the bag's first "
                                   "message.")

    def usage(_args: argparse.Namespace) -> int:  # ``labels`` without an action
        p.print_help()
        return 2

    p.set_defaults(func=usage)
    actions = p.add_subparsers(dest="labels_command", metavar="ACTION")

    ex = actions.add_parser(
        "export", help="write intervals in another tool's format",
        description="Write the intervals of each bag (its label file, else the automatic "
                    "intervals) or label file (BAG.contact.json). Without --out one input "
                    "goes to stdout; --out DIR writes DIR/NAME<suffix> per input (suffixes: "
                    + ", ".join(f"{k} {v}" for k, v in EXPORT_SUFFIXES.items())
                    + "); --out FILE takes one input. Times are seconds from the bag's first "
                    "message, except with --with-audio.")
    ex.add_argument("inputs", nargs="+", type=Path, metavar="BAG_OR_LABELFILE")
    ex.add_argument("--format", "-f", choices=FORMATS,
                    help="output format (default: from the --out file's suffix)")
    ex.add_argument("--out", "-o", metavar="DIR|FILE",
                    help="output folder (several inputs, an existing folder, or a name "
                         "ending in /) or file")
    ex.add_argument("--with-audio", action="store_true",
                    help="Audacity only (-f audacity -o OUT.txt): also write the bag's audio "
                         "as decoded (all channels, 32-bit float; denoised mono with "
                         "--noise-ref / --denoise) as OUT.wav beside the labels, and time the "
                         "labels from the WAV's FIRST SAMPLE, not from the bag's first "
                         "message (the audio can start before or after it), so they line up "
                         "when both are opened in Audacity")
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
    im.add_argument("--with-audio", action="store_true",
                    help="FILE is timed from the first sample of the bag's audio, as "
                         "'labels export -f audacity --with-audio' writes it (a track edited "
                         "in Audacity against that WAV), not from the bag's first message: "
                         "its times are moved by the audio's offset (the reading options say "
                         "how the bag's audio is read)")
    common.add_read_options(im)  # also --config: its preset and parameters go into a new file
    common.add_debug(im)
    im.set_defaults(func=run_import)

    ap = actions.add_parser(
        "apply-params", help="segment the bags of one embodiment again with one bag's "
                             "parameters (preview first)",
        description="Take the segmentation parameters from the label file of the --from bag "
                    "(fixed there with tune or annotate), segment every bag of its embodiment "
                    "found in DIR_OR_BAG again with them, print what would change (per bag, "
                    "then '12 bags change: +3 contact intervals, -1, boundaries moved by up "
                    "to 0.200 s'), then write the label files (atomically, old ones kept as "
                    ".bak). Manual intervals are kept; each file's history records where the "
                    "parameters came from, who applied them and when. A label file an editor "
                    "holds is skipped. Exit status: 0, or the highest error code of the "
                    "failed bags.")
    ap.add_argument("targets", nargs="+", type=Path, metavar="DIR_OR_BAG")
    ap.add_argument("--from", dest="source", type=Path, required=True, metavar="BAG",
                    help="the bag whose label file holds the parameters")
    ap.add_argument("--embodiment", choices=("probe", "robot", "any"),
                    help="which bags found get them (default: the --from bag's embodiment, "
                         "from the file names; any: every bag named or found)")
    ap.add_argument("--dry-run", action="store_true", help="print the preview, write nothing")
    ap.add_argument("--yes", "-y", action="store_true",
                    help="write without asking (needed when stdin is no terminal)")
    g = ap.add_argument_group("denoising (each bag's own) and label files")
    g.add_argument("--noise-ref", type=Path, help="noise reference WAV of every bag (default: "
                   "the config's per-embodiment references)")
    g.add_argument("--denoise", choices=["reference", "adaptive", "off"], default=None,
                   help="denoise mode (default: reference when the bag has a reference)")
    g.add_argument("--no-denoise", action="store_true", help="same as --denoise off")
    g.add_argument("--labels-dir", type=Path, help="folder of label files (default: beside "
                   "each bag)")
    common.add_executor_options(ap)
    common.add_read_options(ap)
    common.add_debug(ap)
    ap.set_defaults(func=run_apply_params)


def run_export(args: argparse.Namespace) -> int:
    from contact_viewer.commands.labels_io import ExportSettings, export_label_files
    from contact_viewer.errors import ConfigError

    if args.out is None and len(args.inputs) > 1:
        raise ConfigError("several inputs need --out DIR (one file each)")
    out = Path(args.out) if args.out is not None else None
    settings = ExportSettings(format=args.format, out=out,
                              out_is_dir=True if args.out and args.out.endswith(("/", os.sep))
                              else None,
                              session=common.bag_settings(args), with_audio=args.with_audio)
    run = export_label_files(args.inputs, settings, common.progress(args))
    for item in run.exported:
        if item.target is None:
            sys.stdout.write(item.text)
        else:
            print(f"{item.input}: {len(item.segments)} intervals from {item.origin} -> "
                  f"{item.target}" + ("" if item.audio is None else
                                      f" (timed from the first sample of {item.audio}, "
                                      f"which is at {item.audio_offset_s:+.3f} s from the "
                                      "bag's start)"),
                  file=sys.stderr)
    return run.exit_status


def run_import(args: argparse.Namespace) -> int:
    from contact_viewer.commands.labels_io import ImportSettings, import_label_file
    from contact_viewer.segments.params import preset

    config = common.load_app_config(args)
    settings = ImportSettings(format=args.format, label=args.label, labels_dir=args.labels_dir,
                              preset=args.preset or config.preset,
                              params=preset(args.preset) if args.preset else config.params,
                              with_audio=args.with_audio,
                              read=common.read_options(args, config))
    result = import_label_file(args.file, args.bag, settings, common.progress(args))
    print(f"{result.bag}: {len(result.segments)} intervals from {args.file} ({result.format}) "
          f"-> {result.label_file}" + ("" if result.replaced is None else
                                       f" (previous version kept as "
                                       f"{result.label_file.name}.bak)"))
    return 0


def run_apply_params(args: argparse.Namespace) -> int:
    from contact_viewer.commands.params import ApplySettings, apply_params, preview_params
    from contact_viewer.errors import ConfigError

    settings = ApplySettings(session=common.bag_settings(args), embodiment=args.embodiment,
                             executor=common.executor_settings(args))
    preview = preview_params(args.source, args.targets, settings,
                             common.progress(args, lines=True))
    print(preview.text())
    if preview.interrupted or args.dry_run or not preview.changing:
        if args.dry_run:
            print("(--dry-run: nothing written)")
        return preview.exit_status
    if not args.yes:
        if not sys.stdin.isatty():
            raise ConfigError("stdin is no terminal: pass --yes to write the label files, or "
                              "--dry-run to preview only")
        n = len(preview.changing)
        answer = input(f"write {n} label file{'s' if n != 1 else ''}? [y/N] ")
        if answer.strip().lower() not in ("y", "yes"):
            print("nothing written")
            return preview.exit_status
    run = apply_params(preview, progress=common.progress(args, lines=True))
    print(run.summary())
    return run.exit_status

"""Options shared by several commands, turning them into the commands' typed settings, and
the error handling at the CLI edge (the only place a ContactViewerError becomes a message).

Nothing here imports numpy or Rerun at module level: ``--help`` stays light.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, TypeAlias, TypeVar

from contact_viewer import stopping
from contact_viewer.errors import ContactViewerError

if TYPE_CHECKING:
    from contact_viewer.commands.executor import ExecutorSettings
    from contact_viewer.commands.progress import Progress
    from contact_viewer.commands.settings import AnalysisChoice, BagSettings
    from contact_viewer.commands.view import ViewerOutput
    from contact_viewer.config import AppConfig
    from contact_viewer.model.device import EncoderRuntime
    from contact_viewer.session.analysis import AnalysisSettings
    from contact_viewer.streams.options import ReadOptions

#: What each subcommand's ``register(sub)`` is given: ``parser.add_subparsers()``.
Subcommands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

_T = TypeVar("_T")

#: ``--window-rule`` choices and default of ``dataset``, ``train`` and ``evaluate`` (the
#: library's ``segments.windows.WINDOW_RULES`` / ``DEFAULT_WINDOW_RULE``, written out so
#: that ``--help`` imports no numpy; a test keeps them equal).
WINDOW_RULES = ("majority", "inside")
DEFAULT_WINDOW_RULE = "majority"

PARAM_FLAGS = {
    "alpha_offset": "T_contact = F_noise + (F_signal - F_noise) * ALPHA, in [0, 1]",
    "beta_factor": "T_non-contact = BETA * T_contact, in (0, 1]",
    "delta_min_s": "minimum interval duration, seconds",
    "gamma_squeeze_s": "merge contact intervals closer than this, seconds",
    "smoothing_s": "envelope moving-average window, seconds",
    "min_contrast": "no contact when F_signal < MIN_CONTRAST * F_noise (1: off, the default)",
    "noise_k": "contact must exceed the noise floor's median level by NOISE_K robust standard "
               "deviations (dB) for delta_min in total (default 5)",
    "noise_percentile": "percentile of E giving F_noise",
    "signal_percentile": "percentile of E giving F_signal",
}


def error(message: str) -> None:
    print(f"contact-viewer: error: {message}", file=sys.stderr)


def warn(message: str) -> None:
    print(f"contact-viewer: warning: {message}", file=sys.stderr)


def add_debug(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def add_executor_options(parser: argparse.ArgumentParser, *, jobs_alias: bool = False) -> None:
    """``--executor local|dask``, ``--workers N`` (also ``--jobs`` / ``-j`` with
    ``jobs_alias``) and ``--scheduler tcp://HOST:PORT`` (``commands.executor``)."""
    g = parser.add_argument_group("where the per-bag work runs")
    flags = ("--workers", "--jobs", "-j") if jobs_alias else ("--workers",)
    g.add_argument(*flags, dest="workers", type=int, metavar="N",
                   help="worker processes (default: 1 with --executor local, i.e. this "
                        "process; one per CPU with a local dask cluster; 0 = one per CPU)")
    g.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local: this process or --workers local processes (default); dask: "
                        "Dask distributed (pip install 'contact-viewer[distributed]'), a "
                        "local cluster on 127.0.0.1 or the one --scheduler names")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler (with --executor dask); its workers must "
                        "see the bags, label folders and cache at the same paths")


def executor_settings(args: argparse.Namespace) -> ExecutorSettings:
    """The executor options (:func:`add_executor_options`)."""
    from contact_viewer.commands.executor import ExecutorSettings

    workers = args.workers if args.workers is not None else \
        (0 if args.executor == "dask" else 1)
    return ExecutorSettings(kind=args.executor, workers=workers, scheduler=args.scheduler)


def add_read_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("reading")
    g.add_argument("--config", type=Path, help="TOML config file (topics, audio, denoise, ...)")
    g.add_argument("--audio-topic", help="contact-mic topic (default: found by what its "
                   "messages hold; names any topic whose message has one numeric sample array)")
    g.add_argument("--image-topic", help="primary camera topic (default: by message type)")
    g.add_argument("--wrench-topic", help="force-torque topic (default: by message type)")
    g.add_argument("--audio-rate", type=int, help="Hz, when the recorder gives no rate (no "
                   "info topic, none in its messages; default 22050; 1000 to 768000)")
    g.add_argument("--audio-channels", type=int, help="when the recorder gives no channel "
                   "count (no info topic, none in its messages; default 1)")
    g.add_argument("--audio-format", help="sample coding when the recorder gives none "
                   "(uint8[] bytes with no info topic: audio_common without AudioInfo): "
                   "S16LE (default), F32LE, S32LE, S24LE, U8, ..., or auto: the coding (and "
                   "rate and channels where not given) the bytes fit best, when one clearly "
                   "wins; a typed sample array (float32[], int16[]) is read as its type")
    g.add_argument("--force-reading", action="store_true", default=None,
                   help="read the audio even when its decoded duration is far from its "
                   "messages' span (an error otherwise: the reading must be wrong)")
    g.add_argument("--clock", choices=["receive", "header"], default=None,
                   help="time base: bag receive time (default) or header stamps")
    g.add_argument("--audio-stamp", choices=["start", "end"], default=None,
                   help="what an audio message's time marks: its buffer's first sample or "
                   "the buffer's end (default: end for receive times, start for header stamps)")


def add_analysis_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("segmentation")
    g.add_argument("--preset", help="parameter preset: paper (default) or tree_classifier")
    for name, text in PARAM_FLAGS.items():
        flag = "--" + name.removesuffix("_s").replace("_", "-")
        g.add_argument(flag, dest=name, type=float, metavar=name.removesuffix("_s").upper(),
                       help=text)
    g.add_argument("--label", help="class of the bag (default: first of leaf, twig, trunk, "
                   "ambient in the file name)")
    g.add_argument("--noise-ref", type=Path, help="noise reference WAV (the embodiment's noise "
                   "alone): denoise against it and segment the denoised signal (overrides the "
                   "config's per-embodiment references)")
    g.add_argument("--denoise", choices=["reference", "adaptive", "off"], default=None,
                   help="reference: stationary spectral gating against the noise reference's "
                   "spectrum (the default when the bag has a reference); adaptive: noisereduce "
                   "non-stationary gating that estimates the noise from the recording itself, no "
                   "reference (what the authors' scripts ran); off: no denoising (the default "
                   "without a reference)")
    g.add_argument("--no-denoise", action="store_true", help="same as --denoise off: ignore "
                   "configured noise references")
    g.add_argument("--labels-dir", type=Path, help="folder of label files (default: beside each "
                   "bag, or ~/.local/share/contact-viewer/labels when its folder is read-only)")


def add_window_rule_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--window-rule majority|inside``: which windows get a class (``what`` they are for)."""
    p.add_argument("--window-rule", choices=WINDOW_RULES, default=DEFAULT_WINDOW_RULE,
                   help=f"which windows get a class ({what}): majority = at least half of the "
                        "window in one class, inside = all of it; coverage is summed over "
                        f"all intervals of a class (default {DEFAULT_WINDOW_RULE}, the rule "
                        "training was measured to work best with)")


def add_encoder_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("fusion encoders (local checkpoints; nothing is downloaded)")
    g.add_argument("--ast", type=Path, metavar="DIR", help="transformers AST checkpoint folder")
    g.add_argument("--clap", type=Path, metavar="DIR",
                   help="transformers CLAP checkpoint folder (with preprocessor_config.json)")
    g.add_argument("--vit", type=Path, metavar="FILE",
                   help="timm ViT-B/16 weights (.safetensors, or a folder holding "
                        "model.safetensors); leave out for an audio-only model")


def add_device_options(p: argparse.ArgumentParser) -> None:
    """``--device``, ``--batch-size``, ``--half``: where the fusion encoders run
    (``model.device.EncoderRuntime``)."""
    g = p.add_argument_group("fusion encoders' device (also [model] in --config)")
    g.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None,
                   help="auto (default): a GPU when torch sees one, else the CPU")
    g.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="windows per encoder forward pass (default 8)")
    g.add_argument("--half", action=argparse.BooleanOptionalAction, default=None,
                   help="float16 encoders (GPU only; default off)")


def encoder_runtime(args: argparse.Namespace) -> EncoderRuntime:
    """The device options (:func:`add_device_options`) on top of the config's ``[model]``
    (the command line wins; neither: ``EncoderRuntime``'s defaults).

    Raises:
        ConfigError: a bad ``[model]`` value, naming the config file.
        ParameterError: a ``--batch-size`` below 1.
    """
    from contact_viewer.model.device import EncoderRuntime

    config = load_app_config(args).model
    chosen = {"device": args.device, "batch_size": args.batch_size, "half": args.half}
    values = {k: config.get(k) if v is None else v for k, v in chosen.items()}
    return EncoderRuntime(**{k: v for k, v in values.items() if v is not None})


def add_output_options(p: argparse.ArgumentParser) -> None:
    """Where recordings go (``view``, ``evaluate``, ``demo``): see ``ViewerOutput``."""
    g = p.add_argument_group("output (default: spawn the native viewer)")
    mode = g.add_mutually_exclusive_group()
    mode.add_argument("--save", type=Path, metavar="OUT.rrd",
                      help="write an .rrd (a folder of them for several bags)")
    mode.add_argument("--serve", action="store_true",
                      help="serve a web viewer (bound to --bind, 127.0.0.1 by default)")
    mode.add_argument("--connect", metavar="URL",
                      help="send to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    g.add_argument("--bind", default="127.0.0.1", help="address for --serve (default 127.0.0.1)")
    g.add_argument("--port", type=int, default=9876,
                   help="gRPC port of the viewer started (or already running there) or of "
                        "--serve (default 9876)")
    g.add_argument("--web-port", type=int, default=9090, help="web viewer port for --serve")
    g.add_argument("--blueprint", default="default",
                   help="layout name (default, audio) or a .rbl file")
    g.add_argument("--raw-images", action="store_true",
                   help="log raw frames uncompressed (default: JPEG, quality 85)")


# -- argparse -> typed settings -------------------------------------------------------------

def load_app_config(args: argparse.Namespace) -> AppConfig:
    from contact_viewer.config import load_config

    return load_config(getattr(args, "config", None))


def read_options(args: argparse.Namespace, config: AppConfig) -> ReadOptions:
    """The config file's reading options with the command line's on top."""
    from dataclasses import replace

    from contact_viewer.bag.roles import TopicOverrides

    base = config.read
    topics = TopicOverrides(audio=args.audio_topic or base.topics.audio,
                            image=args.image_topic or base.topics.image,
                            wrench=args.wrench_topic or base.topics.wrench)
    def given(value: _T | None, fallback: _T) -> _T:
        # `is None`, not `or`: --audio-rate 0 is a value to refuse, not "not given".
        return fallback if value is None else value

    return replace(base, topics=topics,
                   audio_rate=given(args.audio_rate, base.audio_rate),
                   audio_channels=given(args.audio_channels, base.audio_channels),
                   audio_format=given(args.audio_format, base.audio_format),
                   clock=given(args.clock, base.clock),
                   audio_stamp=given(getattr(args, "audio_stamp", None), base.audio_stamp),
                   force_reading=given(getattr(args, "force_reading", None),
                                       base.force_reading))


def analysis_choice(args: argparse.Namespace, config: AppConfig) -> AnalysisChoice:
    """The config file's segmentation and denoising with the command line's on top."""
    from contact_viewer.commands.settings import AnalysisChoice

    changes = {k: getattr(args, k) for k in PARAM_FLAGS if getattr(args, k, None) is not None}
    return AnalysisChoice.from_config(
        config, preset_name=getattr(args, "preset", None), changes=changes,
        label=getattr(args, "label", None), denoise=getattr(args, "denoise", None),
        no_denoise=getattr(args, "no_denoise", False), noise_ref=getattr(args, "noise_ref", None))


def analysis_settings(args: argparse.Namespace, config: AppConfig, bag: Path) -> AnalysisSettings:
    """One bag's analysis settings from the command line and the config file."""
    return analysis_choice(args, config).for_bag(bag)


def bag_settings(args: argparse.Namespace) -> BagSettings:
    """Reading (``--config`` and the reading options), segmentation and ``--labels-dir``."""
    from contact_viewer.commands.settings import BagSettings

    config = load_app_config(args)
    return BagSettings(read=read_options(args, config), analysis=analysis_choice(args, config),
                       labels_dir=getattr(args, "labels_dir", None))


def viewer_output(args: argparse.Namespace) -> ViewerOutput:
    """The output options (:func:`add_output_options`)."""
    from contact_viewer.commands.view import ViewerOutput

    return ViewerOutput(save=args.save, serve=args.serve, connect=args.connect, bind=args.bind,
                        port=args.port, web_port=args.web_port, blueprint=args.blueprint,
                        raw_images=args.raw_images)


def encoder_overrides(args: argparse.Namespace) -> dict[str, Path]:
    """``--ast/--clap/--vit`` as encoder name -> path."""
    return {n: Path(getattr(args, n)) for n in ("ast", "clap", "vit")
            if getattr(args, n, None) is not None}


def progress(args: argparse.Namespace, *, lines: bool = False, warnings: bool = True
             ) -> Progress:
    """The reporter commands print through: bar and messages on stderr, notes on stdout."""
    from contact_viewer.commands.progress import Progress

    return Progress.console(lines=lines, debug=getattr(args, "debug", False),
                            warnings=warnings)


def print_recordings(paths: list[Path]) -> None:
    """Say where the recordings were saved and how to open them."""
    for path in paths:
        print(f"saved {path}; open it with: rerun {path}")


def run_guarded(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a command; a ContactViewerError becomes one stderr line and its exit status."""
    try:
        return func(args)
    except ContactViewerError as err:
        if getattr(args, "debug", False):
            traceback.print_exc()
        error(str(err))
        return err.exit_code
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (contact_viewer.stopping)
        error(stopping.reason())
        return stopping.exit_status()

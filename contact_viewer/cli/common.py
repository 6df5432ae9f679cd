"""Options shared by several commands, and the error handling at the CLI edge."""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from contact_viewer.errors import ConfigError, ContactViewerError

if TYPE_CHECKING:
    from contact_viewer.config import AppConfig
    from contact_viewer.session.analysis import AnalysisSettings
    from contact_viewer.signals.denoise import DenoiseMode
    from contact_viewer.streams.options import ReadOptions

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


def add_read_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("reading")
    g.add_argument("--config", type=Path, help="TOML config file (topics, audio, denoise, ...)")
    g.add_argument("--audio-topic", help="contact-mic topic (default: by message type)")
    g.add_argument("--image-topic", help="primary camera topic (default: by message type)")
    g.add_argument("--wrench-topic", help="force-torque topic (default: by message type)")
    g.add_argument("--audio-rate", type=int, help="Hz, when the bag has no AudioInfo "
                   "(default 22050)")
    g.add_argument("--audio-channels", type=int, help="when the bag has no AudioInfo "
                   "(default 1)")
    g.add_argument("--audio-format", help="sample coding when the bag has no AudioInfo: "
                   "S16LE (default), F32LE, S32LE, S24LE, U8, ...")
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


def load_app_config(args: argparse.Namespace) -> AppConfig:
    from contact_viewer.config import load_config

    return load_config(getattr(args, "config", None))


def read_options(args: argparse.Namespace, config: AppConfig) -> ReadOptions:
    from dataclasses import replace

    from contact_viewer.bag.roles import TopicOverrides

    base = config.read
    topics = TopicOverrides(audio=args.audio_topic or base.topics.audio,
                            image=args.image_topic or base.topics.image,
                            wrench=args.wrench_topic or base.topics.wrench)
    return replace(base, topics=topics,
                   audio_rate=args.audio_rate or base.audio_rate,
                   audio_channels=args.audio_channels or base.audio_channels,
                   audio_format=args.audio_format or base.audio_format,
                   clock=args.clock or base.clock,
                   audio_stamp=getattr(args, "audio_stamp", None) or base.audio_stamp)


def analysis_settings(args: argparse.Namespace, config: AppConfig, bag: Path) -> AnalysisSettings:
    from contact_viewer.segments.params import preset
    from contact_viewer.session.analysis import AnalysisSettings, embodiment_from_filename

    preset_name = args.preset or config.preset
    params = preset(preset_name) if args.preset else config.params
    changes = {k: getattr(args, k) for k in PARAM_FLAGS if getattr(args, k, None) is not None}
    if changes:
        params = params.replace(**changes)
    mode: DenoiseMode | None = getattr(args, "denoise", None) or config.denoise_mode
    if getattr(args, "no_denoise", False):
        if getattr(args, "denoise", None) not in (None, "off"):
            raise ConfigError(f"--no-denoise contradicts --denoise {args.denoise}")
        mode = "off"
    noise = None
    if mode != "off":
        embodiment = embodiment_from_filename(bag)
        noise = args.noise_ref or config.noise_refs.get(embodiment)
        if mode == "reference" and noise is None:
            raise ConfigError(f"--denoise reference: no noise reference for this {embodiment} "
                              f"bag: pass --noise-ref WAV or set {embodiment} = \"WAV\" under "
                              "[denoise] in the --config file", path=bag)
    return AnalysisSettings(params=params, preset=preset_name if not changes else
                            f"{preset_name}+custom", label=args.label, noise_ref=noise,
                            denoise=mode)


def run_guarded(func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run a command; a ContactViewerError becomes one stderr line and its exit status."""
    try:
        return func(args)
    except ContactViewerError as err:
        if getattr(args, "debug", False):
            traceback.print_exc()
        error(str(err))
        return err.exit_code
    except KeyboardInterrupt:
        error("interrupted")
        return 130


def for_each_bag(bags: list[Path], args: argparse.Namespace,
                 func: Callable[[Path], None]) -> int:
    """Call ``func`` per bag; a failing bag is reported and the others still run.

    Returns the highest exit status of the failures (0 if none failed).
    """
    status = 0
    for bag in bags:
        try:
            func(bag)
        except ContactViewerError as err:
            if args.debug:
                traceback.print_exc()
            error(str(err) if err.path is not None else f"{bag}: {err}")
            status = max(status, err.exit_code)
    return status

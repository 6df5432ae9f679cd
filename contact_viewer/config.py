"""The optional TOML config file; the reading options it sets are :mod:`contact_viewer.streams.options`.

The config file holds what a lab sets once for its recorder (topics, audio format, the
noise references per embodiment, segmentation parameters). Command-line options override it.

Example ``contact-viewer.toml``::

    [topics]
    audio = "/audio"
    image = "/camera1/color/image_raw"
    wrench = "/ft_sensor"

    [audio]          # used only where the recorder gives no rate, channels or coding
    rate = 22050     # Hz, 1000 to 768000
    channels = 1
    format = "S16LE" # or "auto": the reading the bytes fit best, when one clearly wins
    stamp = "end"    # always used: an audio message's time marks its buffer's "end" / "start"
    force_reading = false  # true: read audio even when its duration misfits its messages

    [segmentation]
    preset = "paper"
    alpha_offset = 0.2

    [denoise]        # noise references per embodiment (relative to the config file)
    probe = "humming.wav"
    robot = "robo_humming.wav"
    mode = "reference"   # optional: "reference" (default with a reference), "adaptive", "off"

    [augment]        # train's augmentation (contact_viewer.model.augment.AugmentSettings)
    enabled = true   # optional: augment without --augment
    copies = 2
    pitch_semitones = 2.0
    noise_snr_db = [30, 20, 10]

    [augment.noise]  # motor-noise WAVs injected per embodiment (relative to the config file)
    probe = ["robo_humming.wav"]

    [model]          # where the fusion encoders run (train, evaluate, view --model, embed)
    device = "auto"  # "auto", "cpu" or "cuda"; --device wins
    batch_size = 8   # windows per encoder forward pass; --batch-size wins
    half = false     # float16 encoders on a GPU; --half / --no-half win
"""

from __future__ import annotations

import contextlib
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from contact_viewer.bag.roles import TopicOverrides
from contact_viewer.errors import ConfigError, ParameterError, check_parameters, one_of
from contact_viewer.segments.params import SegmentationParams, preset
from contact_viewer.signals.denoise import DENOISE_MODES, DenoiseMode
from contact_viewer.streams.options import ReadOptions


@dataclass(frozen=True)
class AppConfig:
    """Everything a config file can set, with defaults.

    ``noise_refs`` maps an embodiment (``probe``, ``robot``) to its noise reference WAV;
    ``denoise_mode`` is ``[denoise] mode`` (None: ``reference`` when the bag's embodiment has
    a reference, else ``off``). ``augment`` holds ``[augment]``'s ranges (the fields of
    ``model.augment.AugmentSettings``, checked there), ``augment_enabled`` its ``enabled``,
    ``augment_noise`` the motor-noise WAVs of ``[augment.noise]`` per embodiment.
    ``model`` holds ``[model]``'s keys that are set (``device``, ``batch_size``, ``half``:
    the fields of ``model.device.EncoderRuntime``, checked here).
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    preset: str = "paper"
    params: SegmentationParams = field(default_factory=SegmentationParams)
    noise_refs: dict[str, Path] = field(default_factory=dict)
    source: Path | None = None
    denoise_mode: DenoiseMode | None = None
    augment: dict[str, Any] = field(default_factory=dict)
    augment_enabled: bool = False
    augment_noise: dict[str, tuple[Path, ...]] = field(default_factory=dict)
    model: dict[str, Any] = field(default_factory=dict)


_SECTIONS = {"topics", "audio", "segmentation", "denoise", "augment", "model"}
#: ``[model] device`` choices (``model.device.DEVICES``, written out: config sits below the
#: model layer; a test keeps them equal).
MODEL_DEVICES = ("auto", "cpu", "cuda")
#: ``[augment]``'s keys and their types (a number list: ``list``).
_AUGMENT_KEYS: dict[str, type] = {
    "enabled": bool, "copies": int, "pitch_semitones": float, "stretch": float,
    "gain_db": float, "polarity_p": float, "clip_p": float, "noise_snr_db": list,
    "motor_p": float, "motor_gain_db": list, "rotate_deg": float, "noise": dict}


def load_config(path: Path | None) -> AppConfig:
    """Read a TOML config file (None: the defaults). Raises ConfigError naming the file."""
    if path is None:
        return AppConfig()
    try:
        data: dict[str, Any] = tomllib.loads(path.read_text())
    except FileNotFoundError as err:
        raise ConfigError("config file not found", path=path) from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"config file is not valid TOML: {err}", path=path) from err
    unknown = set(data) - _SECTIONS
    if unknown:
        raise ConfigError(f"unknown section(s) {', '.join(sorted(unknown))}; "
                          f"known: {', '.join(sorted(_SECTIONS))}", path=path)
    for section, value in data.items():
        if not isinstance(value, dict):
            raise ConfigError(f"[{section}] must be a table, got {value!r}", path=path)
    topics = data.get("topics", {})
    audio = data.get("audio", {})
    seg = dict(data.get("segmentation", {}))
    _check_keys(path, "topics", topics, {"audio": str, "image": str, "wrench": str})
    _check_keys(path, "audio", audio, {"rate": int, "channels": int, "format": str,
                                       "clock": str, "stamp": str, "force_reading": bool})
    # Values are checked where they are defined (ReadOptions, SegmentationParams, the denoise
    # modes), with the one idiom (errors.check_parameters); here they get the file's context.
    with _section(path, "audio"):
        read = ReadOptions(
            topics=TopicOverrides(audio=topics.get("audio"), image=topics.get("image"),
                                  wrench=topics.get("wrench")),
            audio_rate=audio.get("rate"),
            audio_channels=audio.get("channels"),
            audio_format=audio.get("format"),
            clock=audio.get("clock", "receive"),
            audio_stamp=audio.get("stamp"),
            force_reading=audio.get("force_reading", False),
        )
    with _section(path, "segmentation"):
        preset_name = seg.pop("preset", "paper")
        params = preset(preset_name).replace(**seg)
    denoise = dict(data.get("denoise", {}))
    mode = denoise.pop("mode", None)
    with _section(path, "denoise"):
        check_parameters([("mode", mode, mode is None or mode in DENOISE_MODES,
                           one_of(DENOISE_MODES))])
    for name, value in denoise.items():
        if not isinstance(value, str):
            raise ConfigError(f"[denoise] {name} = {value!r} must be a path (string) to the "
                              f"noise reference WAV of embodiment {name!r}", path=path)
    refs = {name: (path.parent / value).resolve() for name, value in denoise.items()}
    augment, enabled, augment_noise = _augment_section(path, dict(data.get("augment", {})))
    return AppConfig(read=read, preset=preset_name, params=params, noise_refs=refs, source=path,
                     denoise_mode=mode, augment=augment, augment_enabled=enabled,
                     augment_noise=augment_noise,
                     model=_model_section(path, dict(data.get("model", {}))))


def _model_section(path: Path, table: dict[str, Any]) -> dict[str, Any]:
    """``[model]``: the encoders' ``device``, ``batch_size`` and ``half``, checked."""
    unknown = sorted(set(table) - {"device", "batch_size", "half"})
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(unknown)} in [model]; known: device, "
                          "batch_size, half", path=path)
    device = table.get("device")
    if device is not None and device not in MODEL_DEVICES:
        raise ConfigError(f"[model] device = {device!r} must be one of "
                          f"{', '.join(MODEL_DEVICES)}", path=path)
    batch = table.get("batch_size")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int)
                              or batch < 1):
        raise ConfigError(f"[model] batch_size = {batch!r} must be a whole number >= 1 "
                          "(windows per encoder forward pass)", path=path)
    half = table.get("half")
    if half is not None and not isinstance(half, bool):
        raise ConfigError(f"[model] half = {half!r} must be true or false", path=path)
    return table


def _augment_section(path: Path, table: dict[str, Any]
                     ) -> tuple[dict[str, Any], bool, dict[str, tuple[Path, ...]]]:
    """``[augment]``: its ranges, ``enabled``, and ``[augment.noise]``'s WAVs per embodiment
    (paths relative to the config file). Types are checked here, ranges by AugmentSettings."""
    unknown = sorted(set(table) - set(_AUGMENT_KEYS))
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(unknown)} in [augment]; known: "
                          f"{', '.join(_AUGMENT_KEYS)}", path=path)
    for key, value in table.items():
        kind = _AUGMENT_KEYS[key]
        number = isinstance(value, int | float) and not isinstance(value, bool)
        ok = {bool: isinstance(value, bool), int: number and isinstance(value, int),
              float: number, dict: isinstance(value, dict),
              list: isinstance(value, list) and all(
                  isinstance(v, int | float) and not isinstance(v, bool) for v in value)}[kind]
        if not ok:
            what = {bool: "true or false", int: "an integer", float: "a number",
                    dict: "a table", list: "a list of numbers"}[kind]
            raise ConfigError(f"[augment] {key} = {value!r} must be {what}", path=path)
    noise: dict[str, tuple[Path, ...]] = {}
    for embodiment, wavs in table.pop("noise", {}).items():
        names = [wavs] if isinstance(wavs, str) else wavs
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ConfigError(f"[augment.noise] {embodiment} = {wavs!r} must be a path or a "
                              f"list of paths to motor-noise WAVs", path=path)
        noise[embodiment] = tuple((path.parent / n).resolve() for n in names)
    enabled = bool(table.pop("enabled", False))
    return {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}, enabled, noise


@contextlib.contextmanager
def _section(path: Path, section: str) -> Iterator[None]:
    """ParameterError from the values of ``[section]`` as a ConfigError naming the file."""
    try:
        yield
    except ParameterError as err:
        raise ConfigError(f"[{section}] {err.message}", path=path) from err


def _check_keys(path: Path, section: str, table: dict[str, Any], known: dict[str, type]) -> None:
    """Refuse unknown keys (a typo would be silently ignored) and values of the wrong type."""
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(unknown)} in [{section}]; "
                          f"known: {', '.join(known)}", path=path)
    what = {int: "an integer", str: "a string", bool: "true or false"}
    for key, kind in known.items():
        value = table.get(key)
        if value is not None and (not isinstance(value, kind)
                                  or (kind is not bool and isinstance(value, bool))):
            raise ConfigError(f"[{section}] {key} = {value!r} must be {what[kind]}", path=path)

"""The optional TOML config file; the reading options it sets are :mod:`contact_viewer.streams.options`.

The config file holds what a lab sets once for its recorder (topics, audio format, the
noise references per embodiment, segmentation parameters). Command-line options override it.

Example ``contact-viewer.toml``::

    [topics]
    audio = "/audio"
    image = "/camera1/color/image_raw"
    wrench = "/ft_sensor"

    [audio]          # used only when the bag has no AudioInfo
    rate = 22050
    channels = 1
    format = "S16LE"
    stamp = "end"    # always used: an audio message's time marks its buffer's "end" / "start"

    [segmentation]
    preset = "paper"
    alpha_offset = 0.2

    [denoise]        # noise references per embodiment (relative to the config file)
    probe = "humming.wav"
    robot = "robo_humming.wav"
    mode = "reference"   # optional: "reference" (default with a reference), "adaptive", "off"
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
    a reference, else ``off``).
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    preset: str = "paper"
    params: SegmentationParams = field(default_factory=SegmentationParams)
    noise_refs: dict[str, Path] = field(default_factory=dict)
    source: Path | None = None
    denoise_mode: DenoiseMode | None = None


_SECTIONS = {"topics", "audio", "segmentation", "denoise"}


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
                                       "clock": str, "stamp": str})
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
    return AppConfig(read=read, preset=preset_name, params=params, noise_refs=refs, source=path,
                     denoise_mode=mode)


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
    for key, kind in known.items():
        value = table.get(key)
        if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
            raise ConfigError(f"[{section}] {key} = {value!r} must be a{'n' if kind is int else ''} "
                              f"{'integer' if kind is int else 'string'}", path=path)

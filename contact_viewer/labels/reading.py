"""The reading of a bag's audio that a label file's automatic intervals were made from.

A label file's ``reading`` (schema 2, :mod:`.schema`) says how the audio was decoded when
the automatic intervals were made: topic, sample coding, rate, channel count, clock, which
sample a message's time marks, the offset and duration of the decoded audio, and the
denoising. The same bytes read with another rate, channel count or sample coding are another
signal, and intervals made from it do not fit this one: ``session.label_file.check_labels``
compares the stored reading with the current one (:meth:`Reading.changes_to`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.values import TIME_DECIMALS, is_int, is_number

#: ``Reading.stamp``: the audio message time marks the first sample of its buffer
#: (``start``) or the last (``end``); ``unknown`` when the reader did not say.
STAMPS: tuple[str, ...] = ("start", "end", "unknown")

#: Times in ``Reading`` that differ by less than this are equal, seconds (the file keeps
#: microseconds).
READING_TIME_TOLERANCE_S = 2e-6


@dataclass(frozen=True, kw_only=True)
class Reading:
    """How a bag's audio was decoded: what the automatic intervals were computed from.

    Attributes:
        audio_topic: the contact-mic topic.
        format: the sample coding used (``S16LE``, ``F32LE``, ...), from the bag's AudioInfo
            or the reading options.
        sample_rate_hz: sample rate used, Hz.
        channels: channel count used (the analysis mixes them to mono).
        clock: time base, ``receive`` (bag receive times) or ``header`` (header stamps).
        stamp: which sample of a message its time marks, ``start``, ``end`` or ``unknown``
            (see ``STAMPS``).
        audio_offset_s: seconds from the bag's first message to the first audio sample.
        duration_s: decoded audio duration, seconds (sample count / rate).
        denoise: ``off``, ``reference`` or ``adaptive`` (``signals.denoise.DENOISE_MODES``).
        noise_ref: the noise reference for ``reference``: ``{"name": file name, "blake2b":
            hex digest of its bytes}``; None otherwise.
        recorder: the recorder family the audio was read as (``audio_common``,
            ``sounddevice_ros``, ``foxglove_raw_audio``, ``naoqi``, ``generic``); ``unknown``
            in a reading of schema 2, which did not record it.
    """

    audio_topic: str
    format: str
    sample_rate_hz: int
    channels: int
    clock: str
    stamp: str
    audio_offset_s: float
    duration_s: float
    denoise: str = "off"
    noise_ref: Mapping[str, str] | None = None
    recorder: str = "unknown"

    def __post_init__(self) -> None:
        for name in ("audio_offset_s", "duration_s"):
            value = getattr(self, name)
            if is_number(value) and math.isfinite(value):
                object.__setattr__(self, name, round(float(value), TIME_DECIMALS) + 0.0)
        if isinstance(self.noise_ref, Mapping):
            object.__setattr__(self, "noise_ref", dict(self.noise_ref))
        problem = self.problem()
        if problem is not None:
            raise LabelFileError(f"reading: {problem}")

    def problem(self) -> str | None:
        """The first thing wrong with this reading, or None."""
        for name in ("audio_topic", "format", "clock", "recorder"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                return f"{name} must be a non-empty string, found {value!r}"
        for name in ("sample_rate_hz", "channels"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                return f"{name} must be a positive integer, found {value!r}"
        if self.stamp not in STAMPS:
            return f"stamp={self.stamp!r} is not one of {', '.join(STAMPS)}"
        for name in ("audio_offset_s", "duration_s"):
            value = getattr(self, name)
            if not is_number(value) or not math.isfinite(value):
                return f"{name} must be a finite number of seconds, found {value!r}"
        if self.duration_s < 0:
            return f"duration_s must be >= 0 seconds, found {self.duration_s!r}"
        if not isinstance(self.denoise, str) or not self.denoise:
            return f"denoise must be a mode name, found {self.denoise!r}"
        ref = self.noise_ref
        if ref is not None and (not isinstance(ref, Mapping) or set(ref) != {"name", "blake2b"}
                                or not all(isinstance(v, str) and v for v in ref.values())):
            return f"noise_ref must be null or {{name, blake2b}} strings, found {ref!r}"
        return None

    def to_dict(self) -> dict[str, Any]:
        return {
            "audio_topic": self.audio_topic, "format": self.format,
            "sample_rate_hz": self.sample_rate_hz, "channels": self.channels,
            "clock": self.clock, "stamp": self.stamp, "audio_offset_s": self.audio_offset_s,
            "duration_s": self.duration_s, "denoise": self.denoise,
            "noise_ref": None if self.noise_ref is None else dict(self.noise_ref),
            "recorder": self.recorder,
        }

    @classmethod
    def from_dict(cls, data: object, path: Path | str | None = None) -> Reading:
        """Validate the ``reading`` object of a label file (LabelFileError naming it)."""
        keys = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict) or set(data) not in (keys, keys - {"recorder"}):
            found = ", ".join(sorted(data)) if isinstance(data, dict) else type(data).__name__
            raise LabelFileError(f"reading must be null or an object with exactly the keys "
                                 f"{', '.join(sorted(keys))}, found {found}", path=path)
        try:
            return cls(**data)
        except LabelFileError as err:
            raise LabelFileError(err.message, path=path) from err

    def describe(self) -> str:
        """One line for people, e.g. ``F32LE 44100 Hz 2 ch from /audio (sounddevice_ros),
        receive clock (stamp end), 12.35 s, denoise off``."""
        ref = f" ({self.noise_ref['name']})" if self.noise_ref else ""
        return (f"{self.format} {self.sample_rate_hz} Hz {self.channels} ch from "
                f"{self.audio_topic} ({self.recorder}), {self.clock} clock (stamp {self.stamp}), "
                f"{self.duration_s:.2f} s, denoise {self.denoise}{ref}")

    def changes_to(self, other: Reading) -> list[str]:
        """What differs from this reading to ``other``, one phrase each, e.g.
        ``rate 22050 -> 44100 Hz``; empty when they are the same reading."""
        out: list[str] = []

        def differs(a: object, b: object) -> bool:
            if is_number(a) and is_number(b) and not (is_int(a) and is_int(b)):
                return abs(float(a) - float(b)) > READING_TIME_TOLERANCE_S
            return bool(a != b)

        phrases = (
            ("audio_topic", "audio topic {} -> {}"),
            ("format", "format {} -> {}"),
            ("sample_rate_hz", "rate {} -> {} Hz"),
            ("channels", "channels {} -> {}"),
            ("clock", "clock {} -> {}"),
            ("stamp", "stamp {} -> {}"),
            ("denoise", "denoise {} -> {}"),
        )
        for name, phrase in phrases:
            a, b = getattr(self, name), getattr(other, name)
            if differs(a, b):
                out.append(phrase.format(a, b))
        if "unknown" not in (self.recorder, other.recorder) and self.recorder != other.recorder:
            out.append(f"recorder {self.recorder} -> {other.recorder}")
        if self.noise_ref != other.noise_ref and self.denoise == other.denoise:
            names = [r["name"] if r else "none" for r in (self.noise_ref, other.noise_ref)]
            same = names[0] == names[1]
            out.append(f"noise reference {names[0]} -> {names[1]}"
                       + (" (its contents changed)" if same else ""))
        if differs(self.duration_s, other.duration_s):
            out.append(f"decoded duration {self.duration_s:.6g} -> {other.duration_s:.6g} s")
        if differs(self.audio_offset_s, other.audio_offset_s):
            out.append(f"first sample at {self.audio_offset_s:.6f} -> "
                       f"{other.audio_offset_s:.6f} s")
        return out

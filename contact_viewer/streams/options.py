"""How to read a bag: topic overrides, the audio format fallback, the clock, the audio stamp.

These are the reading options of every command (set on the command line or in the TOML config
file, :mod:`contact_viewer.config`); they live with the streams they steer, so reading a bag
needs nothing above this floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from contact_viewer.bag.roles import TopicOverrides
from contact_viewer.errors import check_parameters, one_of
from contact_viewer.streams.audio import (
    AUDIO_STAMPS,
    MAX_SAMPLE_RATE,
    MIN_SAMPLE_RATE,
    SAMPLE_FORMATS,
    AudioStamp,
    normalize_format_name,
)
from contact_viewer.streams.reading_check import AUTO

__all__ = ["AUDIO_STAMPS", "CLOCKS", "AudioStamp", "Clock", "ReadOptions"]

#: Time base: bag receive times, or the messages' header stamps.
Clock = Literal["receive", "header"]
CLOCKS: tuple[Clock, ...] = ("receive", "header")


@dataclass(frozen=True)
class ReadOptions:
    """How to read a bag.

    Checked when made (also by ``dataclasses.replace``): ParameterError names the bad value.

    Attributes:
        topics: topic overrides per role.
        audio_rate: Hz, used when the recorder gives no rate (no info topic, none in its
            messages; default 22050); a rate a sound card records (1 to 768 kHz).
        audio_channels: used when the recorder gives no channel count (default 1).
        audio_format: sample coding used when the recorder gives none (``uint8[]`` bytes
            with no info topic; a typed sample array is read as its type; default S16LE), or
            ``auto``: the reading (coding, and rate and channels where not given) its bytes
            fit best (``streams.diagnose``), when one clearly wins.
        clock: ``receive`` (bag receive time, default) or ``header`` (message header stamps).
        audio_stamp: what the audio messages' times mark: ``end`` (the end of the message's
            buffer: sample 0 is one buffer before the first message) or ``start`` (its first
            sample). None: by convention, ``end`` for receive times (recorders publish a
            full buffer), ``start`` for ``AudioDataStamped`` header stamps (audio_capture
            stamps the buffer's first sample).
        force_reading: read the audio even when its decoded duration is far (more than
            ``streams.diagnose.FIT_TOLERANCE`` times) from its messages' span, which is an
            error otherwise (``streams.reading_check``).
    """

    topics: TopicOverrides = field(default_factory=TopicOverrides)
    audio_rate: int | None = None
    audio_channels: int | None = None
    audio_format: str | None = None
    clock: Clock = "receive"
    audio_stamp: AudioStamp | None = None
    force_reading: bool = False

    def __post_init__(self) -> None:
        rate, channels, fmt = self.audio_rate, self.audio_channels, self.audio_format
        check_parameters([
            ("audio_rate", rate, rate is None or (
                _whole(rate) and MIN_SAMPLE_RATE <= rate <= MAX_SAMPLE_RATE),
             f"an integer from {MIN_SAMPLE_RATE} to {MAX_SAMPLE_RATE} (Hz, what a sound card "
             "records)"),
            ("audio_channels", channels, channels is None or (_whole(channels) and channels >= 1),
             "an integer >= 1"),
            ("audio_format", fmt, fmt is None or (isinstance(fmt, str) and (
                fmt.strip().lower() == AUTO or normalize_format_name(fmt) in SAMPLE_FORMATS)),
             one_of((*SAMPLE_FORMATS, AUTO))),
            ("clock", self.clock, self.clock in CLOCKS, one_of(CLOCKS)),
            ("audio_stamp", self.audio_stamp, self.audio_stamp is None
             or self.audio_stamp in AUDIO_STAMPS, one_of(AUDIO_STAMPS)),
            ("force_reading", self.force_reading, isinstance(self.force_reading, bool),
             "true or false"),
        ])

    @property
    def audio_format_name(self) -> str | None:
        """``audio_format`` as a canonical coding name or ``auto`` (None: not given)."""
        fmt = self.audio_format
        if fmt is None:
            return None
        return AUTO if fmt.strip().lower() == AUTO else normalize_format_name(fmt)

    @property
    def fallback_coding(self) -> str | None:
        """The coding given (canonical name); None when not given or ``auto``."""
        name = self.audio_format_name
        return None if name == AUTO else name


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)

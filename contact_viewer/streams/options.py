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
    SAMPLE_FORMATS,
    AudioStamp,
    normalize_format_name,
)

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
        audio_rate: Hz, used when the bag has no AudioInfo (default 22050).
        audio_channels: used when the bag has no AudioInfo (default 1).
        audio_format: sample coding used when the bag has no AudioInfo (default S16LE).
        clock: ``receive`` (bag receive time, default) or ``header`` (message header stamps).
        audio_stamp: what the audio messages' times mark: ``end`` (the end of the message's
            buffer: sample 0 is one buffer before the first message) or ``start`` (its first
            sample). None: by convention, ``end`` for receive times (recorders publish a
            full buffer), ``start`` for ``AudioDataStamped`` header stamps (audio_capture
            stamps the buffer's first sample).
    """

    topics: TopicOverrides = field(default_factory=TopicOverrides)
    audio_rate: int | None = None
    audio_channels: int | None = None
    audio_format: str | None = None
    clock: Clock = "receive"
    audio_stamp: AudioStamp | None = None

    def __post_init__(self) -> None:
        rate, channels, fmt = self.audio_rate, self.audio_channels, self.audio_format
        check_parameters([
            ("audio_rate", rate, rate is None or (_whole(rate) and rate >= 1), "an integer >= 1 (Hz)"),
            ("audio_channels", channels, channels is None or (_whole(channels) and channels >= 1),
             "an integer >= 1"),
            ("audio_format", fmt, fmt is None or (isinstance(fmt, str)
             and normalize_format_name(fmt) in SAMPLE_FORMATS),
             one_of(SAMPLE_FORMATS)),
            ("clock", self.clock, self.clock in CLOCKS, one_of(CLOCKS)),
            ("audio_stamp", self.audio_stamp, self.audio_stamp is None
             or self.audio_stamp in AUDIO_STAMPS, one_of(AUDIO_STAMPS)),
        ])


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)

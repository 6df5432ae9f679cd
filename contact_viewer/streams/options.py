"""How to read a bag: topic overrides, the audio format fallback, the clock, the audio stamp.

These are the reading options of every command (set on the command line or in the TOML config
file, :mod:`contact_viewer.config`); they live with the streams they steer, so reading a bag
needs nothing above this floor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from contact_viewer.bag.roles import TopicOverrides

#: Time base: bag receive times, or the messages' header stamps.
Clock = Literal["receive", "header"]
CLOCKS: tuple[Clock, ...] = ("receive", "header")

#: What an audio message's time marks: its buffer's first sample, or the buffer's end.
AudioStamp = Literal["start", "end"]
AUDIO_STAMPS: tuple[AudioStamp, ...] = ("start", "end")


@dataclass(frozen=True)
class ReadOptions:
    """How to read a bag.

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

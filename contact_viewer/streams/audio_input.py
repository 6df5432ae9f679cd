"""The audio topic's messages, of any recorder family, into one :class:`AudioAssembler`.

:mod:`contact_viewer.bag.audio_sources` says, per recorder family, where the samples lie,
where the rate and channel count come from and what a stamp marks; :class:`AudioInput`
does it: the sample array's bytes are read straight from each raw message
(:class:`~.rawmsg.FieldReader`; rosbags deserializes only what that cannot walk) and kept
as they are until the format is known. A rate, channel count or coding given per message or
per block (``foxglove_msgs/RawAudio``, ``naoqi_bridge_msgs/AudioBuffer``, the per-block
``sounddevice_ros/AudioInfo``) must stay as the first one said: one stream has one rate, so
a change is a StreamError naming the topic and the time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from contact_viewer.bag.audio_sources import GENERIC, AudioMatch, InfoSource
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.errors import StreamError
from contact_viewer.streams.audio import (
    DEFAULT_CHANNELS,
    DEFAULT_FORMAT,
    DEFAULT_SAMPLE_RATE,
    AudioAssembler,
    AudioFormat,
    checked_format,
    format_from_info,
)
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.rawmsg import FieldReader, Unreadable
from contact_viewer.streams.stamps import FOREIGN_CLOCK_S, foreign_clock_note
from contact_viewer.units import NS_PER_S

__all__ = ["FOXGLOVE_FORMATS", "AudioInput"]

#: ``foxglove_msgs/RawAudio.format`` values and their codings: the schema's comment says
#: "Only 'pcm-s16' is currently supported" (interleaved little-endian).
FOXGLOVE_FORMATS = {"pcm-s16": "S16LE"}

Deserialize = Callable[[Any, str], Any]


def _field(msg: Any, path: str) -> Any:
    for name in path.split("."):
        msg = getattr(msg, name)
    if isinstance(msg, (str, int, float)):
        return msg
    arr = np.asarray(msg)
    return memoryview(np.ascontiguousarray(arr, arr.dtype.newbyteorder("<")).tobytes())


class _Fields:
    """The fields ``paths`` of one message type, from raw bytes (or rosbags when needed)."""

    def __init__(self, msgtype: str, defs: Mapping[str, Any], paths: list[str], is2: bool,
                 deserialize: Deserialize) -> None:
        self.msgtype, self.paths, self.deserialize = msgtype, paths, deserialize
        try:
            self.reader: FieldReader | None = FieldReader(msgtype, defs, paths, is2)
        except Unreadable:
            self.reader = None

    def read(self, raw: Any) -> dict[str, Any]:
        values = self.reader.read(raw) if self.reader is not None else None
        if values is None:
            msg = self.deserialize(raw, self.msgtype)
            values = {p: _field(msg, p) for p in self.paths}
        return values


def _stamp_paths(field: str | None) -> list[str]:
    return [f"{field}.sec", f"{field}.nanosec"] if field else []


class AudioInput:
    """Reads the audio topic (``roles.audio``) and its info topic into :attr:`assembler`.

    Args:
        roles: the chosen topics; ``roles.audio_match`` says how to read the audio.
        defs: the bag's field definitions (rosbags' ``Typestore.fielddefs``).
        is2: the bag is ROS 2 (CDR).
        deserialize: rosbags' ``deserialize(raw, msgtype)``, for what raw reading cannot do.
        options: the fallback format, clock and stamp convention.
        start_ns: the bag's first message (ns), for times in messages.
        warnings: what reading notices is appended here.

    Raises:
        StreamError: the samples' element type is no coding this tool decodes.
    """

    def __init__(self, roles: StreamRoles, defs: Mapping[str, Any], is2: bool,
                 deserialize: Deserialize, options: ReadOptions, start_ns: int,
                 warnings: list[str]) -> None:
        assert roles.audio is not None and roles.audio_match is not None
        match: AudioMatch = roles.audio_match
        self.topic, self.match, self.source = roles.audio, match, match.source
        self.options, self.start_ns, self.warnings = options, start_ns, warnings
        coding = match.coding
        if coding == "":
            raise StreamError(f"audio on {self.topic}: {match.describe()}: {match.element} "
                              "samples are no coding this tool reads (int8, int16, int32, "
                              "float32, float64, or uint8 bytes)")
        asked = options.fallback_coding
        if coding and asked and asked != coding:
            warnings.append(f"--audio-format {options.audio_format} ignored: the samples of "
                            f"{self.topic} are {match.element} ({coding})")
        fallback = AudioFormat(options.audio_rate or DEFAULT_SAMPLE_RATE,
                               options.audio_channels or DEFAULT_CHANNELS,
                               coding or asked or DEFAULT_FORMAT, source="options")
        self.assembler = AudioAssembler(self.topic, fallback, recorder=self.source.recorder)
        src = self.source
        extra = [f for f in (src.coding_field, src.rate_field, src.channels_field) if f]
        self._audio = _Fields(match.msgtype, defs, [match.samples,
                              *_stamp_paths(match.stamp_field), *extra], is2, deserialize)
        self.info: InfoSource | None = roles.info_source
        self.info_topic = roles.audio_info
        self._info: _Fields | None = None
        if self.info is not None and roles.audio_info is not None:
            info = self.info
            paths = [info.rate_field, info.channels_field,
                     *(f for f in (info.format_field, info.coding_field) if f)]
            self._info = _Fields(info.msgtype, defs, paths, is2, deserialize)
        self._first: tuple[str, AudioFormat] | None = None  # who said the format first
        self._count = 0
        self.use_header = options.clock == "header"
        if src is GENERIC:
            self._generic_note()

    def _generic_note(self) -> None:
        m, fmt = self.match, self.assembler.fallback
        rate = ("rate and channels from the info topic " + str(self.info_topic)
                if self.info_topic else
                f"{fmt.sample_rate} Hz, {fmt.channels} ch from --audio-rate/--audio-channels"
                if self.options.audio_rate and self.options.audio_channels else
                f"{fmt.sample_rate} Hz, {fmt.channels} ch assumed (give --audio-rate and "
                "--audio-channels)")
        stamp = (f"; its {m.stamp_field} taken to mark the block's first sample under "
                 "--clock header (--audio-stamp end if it marks the block's end)"
                 if m.stamp_field and self.use_header and not self.options.audio_stamp else "")
        self.warnings.append(f"{self.topic}: read as generic audio, {m.describe()} as "
                             f"{fmt.sample_format}; {rate}{stamp}")

    # -- messages ---------------------------------------------------------------------------

    def add_audio(self, raw: Any, t_ns: int) -> None:
        """One message of the audio topic, received at ``t_ns``."""
        values = self._audio.read(raw)
        stamp_field = self.match.stamp_field
        stamp = (int(values[f"{stamp_field}.sec"]) * NS_PER_S
                 + int(values[f"{stamp_field}.nanosec"])) if stamp_field else None
        assembler = self.assembler
        if assembler.first_ns is None:
            self._time_base(t_ns, stamp)
        self._count += 1
        if self.source.rate_field is not None:
            self._agree(self._message_format(values), f"{self.topic} message {self._count}", t_ns)
        assembler.add(stamp if (self.use_header and stamp is not None) else t_ns,
                      values[self.match.samples])

    def add_info(self, raw: Any, t_ns: int) -> None:
        """One message of the info topic, received at ``t_ns``."""
        if self._info is None or self.info is None:
            return
        if not self.info.per_block and self.assembler.info_format is not None:
            return  # a latched AudioInfo: the first one says it
        values = self._info.read(raw)
        info = self.info
        # The samples' own coding (a typed array) wins over what the info says.
        coding = self.match.coding or (str(values[info.format_field]) if info.format_field
                                       else self.assembler.fallback.sample_format)
        fmt = format_from_info(
            channels=int(values[info.channels_field]), sample_rate=int(values[info.rate_field]),
            sample_format=coding,
            coding_format=str(values[info.coding_field]) if info.coding_field else "",
            topic=str(self.info_topic))
        self._agree(fmt, f"{self.info_topic}", t_ns)

    # -- the format -------------------------------------------------------------------------

    def _checked(self, rate: int, channels: int, coding: str, source: str) -> AudioFormat:
        return checked_format(rate, channels, coding, source=source, where=f"audio on {self.topic}")

    def _message_format(self, values: dict[str, Any]) -> AudioFormat:
        src = self.source
        coding = self.match.coding
        if src.coding_field is not None:
            named = str(values[src.coding_field]).strip().lower()
            coding = FOXGLOVE_FORMATS.get(named)
            if coding is None:
                raise StreamError(
                    f"audio on {self.topic} has format {named!r}; {self.match.msgtype} names "
                    f"only {', '.join(map(repr, FOXGLOVE_FORMATS))} (16-bit little-endian "
                    "PCM), the format read here")
        assert src.rate_field is not None and src.channels_field is not None and coding
        channels = values[src.channels_field]
        n_channels = len(channels) if src.channels_is_length else int(channels)
        return self._checked(int(values[src.rate_field]), n_channels, coding, "message")

    def _agree(self, fmt: AudioFormat, where: str, t_ns: int) -> None:
        """Take the first format said; refuse a later one that differs."""
        if self._first is None:
            self._first = (where, fmt)
            self.assembler.set_info(fmt)
            return
        first = self._first[1]
        if (fmt.sample_rate, fmt.channels, fmt.sample_format) == (
                first.sample_rate, first.channels, first.sample_format):
            return
        at = (t_ns - self.start_ns) / NS_PER_S
        raise StreamError(
            f"audio on {self.topic} changes format at {at:.3f} s ({where}): "
            f"{first.sample_rate} Hz {first.channels} ch {first.sample_format} -> "
            f"{fmt.sample_rate} Hz {fmt.channels} ch {fmt.sample_format}; one stream is read "
            "at one rate: split the bag where it changes")

    # -- the clock --------------------------------------------------------------------------

    def _time_base(self, t_ns: int, stamp: int | None) -> None:
        """Choose the audio's time base at its first message.

        Sets the stamp convention (``--audio-stamp``, else: ``end`` for receive times, the
        family's ``header_marks`` for header stamps) and warns when ``--clock header``
        cannot be honoured: a message without a stamp, and stamps on another clock than
        the bag's, keep the receive times (sample 0 one block before the first one).
        """
        use_header = self.use_header
        short = self.match.msgtype.rsplit("/", 1)[-1]
        if use_header and stamp is None:
            self.warnings.append(f"{self.topic}: {short} has no header stamp; the audio keeps "
                                 "its receive time under --clock header")
            use_header = False
        elif use_header and stamp is not None and abs(t_ns - stamp) > FOREIGN_CLOCK_S * NS_PER_S:
            self.warnings.append(foreign_clock_note(
                f"audio {self.topic}", t_ns - stamp, "audio time taken from the receive times "
                "(sample 0 one buffer before the first message)"))
            use_header = False
        self.use_header = use_header
        self.assembler.time_source = "header" if use_header else "receive"
        self.assembler.stamp = self.options.audio_stamp or (
            self.source.header_marks if use_header else "end")

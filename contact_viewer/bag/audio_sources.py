"""The audio recorders this tool reads: one table entry per recorder family.

An :class:`AudioSource` says where a family's samples lie in its message (a field path),
their coding, where the sample rate and channel count come from (an info topic, the
message's own fields, or the reading options), which field stamps a message and what a time
marks (``end``: the end of the message's block; ``start``: its first sample), and the
family's name that label files record as the audio's provenance (``recorder``).

A topic's audio is found by what its message holds, not only by its type name
(:func:`match_audio`): a family's type (or a same-named copy in another package, e.g. a
vendored ``my_msgs/RawAudio``) must carry the family's fields; any other message whose
definition carries exactly one variable-length numeric array is a ``generic`` candidate,
read only when ``--audio-topic`` names it (sensor images carry one ``uint8[]`` too).

Field definitions are rosbags' ``Typestore.fielddefs`` (``{type: (constants, fields)}``).
Every recorder publishes a block when it is full, so receive times mark the block's end.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final, Literal

__all__ = [
    "AUDIO_SOURCES",
    "GENERIC",
    "INFO_SOURCES",
    "AudioMatch",
    "AudioSource",
    "InfoSource",
    "field_types",
    "match_audio",
    "match_info",
]

#: rosbags' ``pkg/msg/Name`` field definitions: {type: (constants, [(name, node), ...])}.
FieldDefs = Mapping[str, tuple[Any, Any]]
Stamp = Literal["start", "end"]

TIME: Final = "builtin_interfaces/msg/Time"
#: Numeric element types a sample array may have, and the coding each is read as (None:
#: raw bytes whose coding comes from an info message or ``--audio-format``; "": a numeric
#: array of no coding this tool decodes, refused when read).
ARRAY_CODINGS: Final[dict[str, str | None]] = {
    "int8": "S8", "uint8": None, "int16": "S16LE", "int32": "S32LE", "float32": "F32LE",
    "float64": "F64LE", "uint16": "", "uint32": "", "int64": "", "uint64": "",
}


@dataclass(frozen=True)
class AudioSource:
    """How one recorder family's audio messages are read.

    Attributes:
        recorder: the family's name, recorded as the audio's provenance.
        msgtype: the family's message type (rosbags form); empty for ``generic``.
        fields: the (field path, type) pairs a message must carry to be of this family;
            types are spelled ``float32[]``, ``string``, ``builtin_interfaces/msg/Time``.
        samples: path of the sample array.
        coding: the samples' coding (``S16LE``, ``F32LE``); None: from the info topic or
            ``--audio-format`` (``uint8[]`` bytes), or from :attr:`coding_field`.
        coding_field: a string field naming the coding in every message (``pcm-s16``).
        rate_field: field holding the sample rate (Hz) in every message, or None.
        channels_field: field holding the channel count in every message, or None.
        channels_is_length: the channel count is the length of ``channels_field`` (a
            channel map).
        info_types: info message types giving the rate and channels (when the message
            does not).
        stamp_field: path of the message's time stamp (``header.stamp``), or None.
        header_marks: what a stamp marks under ``--clock header``.
        rate_from: where the rate and channels come from, for people (README, ``info``).
    """

    recorder: str
    msgtype: str
    fields: tuple[tuple[str, str], ...]
    samples: str
    coding: str | None = None
    coding_field: str | None = None
    rate_field: str | None = None
    channels_field: str | None = None
    channels_is_length: bool = False
    info_types: tuple[str, ...] = ()
    stamp_field: str | None = None
    header_marks: Stamp = "start"
    rate_from: str = ""


@dataclass(frozen=True)
class InfoSource:
    """An info message giving the sample rate and channel count of an audio topic.

    Attributes:
        recorder: the family it belongs to.
        msgtype: its message type.
        fields: the (field path, type) pairs it must carry.
        rate_field, channels_field: where the rate (Hz) and channel count are.
        format_field: the sample coding (``S16LE``), or None (the audio's own coding).
        coding_field: the container coding (``wave``, ``mp3``), or None.
        per_block: published with every block (each is checked to agree with the first),
            not once.
    """

    recorder: str
    msgtype: str
    fields: tuple[tuple[str, str], ...]
    rate_field: str
    channels_field: str
    format_field: str | None = None
    coding_field: str | None = None
    per_block: bool = False


AUDIO_COMMON_INFO: Final = InfoSource(
    "audio_common", "audio_common_msgs/msg/AudioInfo",
    (("channels", "uint8"), ("sample_rate", "uint32"), ("sample_format", "string"),
     ("coding_format", "string")),
    rate_field="sample_rate", channels_field="channels", format_field="sample_format",
    coding_field="coding_format")
SOUNDDEVICE_INFO: Final = InfoSource(
    "sounddevice_ros", "sounddevice_ros/msg/AudioInfo",
    (("num_channels", "int32"), ("sample_rate", "int32")),
    rate_field="sample_rate", channels_field="num_channels", per_block=True)
INFO_SOURCES: Final = (AUDIO_COMMON_INFO, SOUNDDEVICE_INFO)

AUDIO_SOURCES: Final = (
    AudioSource(
        "audio_common", "audio_common_msgs/msg/AudioData", (("data", "uint8[]"),), "data",
        info_types=(AUDIO_COMMON_INFO.msgtype,),
        rate_from="AudioInfo (often absent: --audio-rate, --audio-channels, --audio-format)"),
    AudioSource(
        "audio_common", "audio_common_msgs/msg/AudioDataStamped",
        (("header.stamp", TIME), ("audio.data", "uint8[]")), "audio.data",
        info_types=(AUDIO_COMMON_INFO.msgtype,), stamp_field="header.stamp",
        header_marks="start",
        rate_from="AudioInfo (often absent: --audio-rate, --audio-channels, --audio-format)"),
    AudioSource(
        "sounddevice_ros", "sounddevice_ros/msg/AudioData",
        (("header.stamp", TIME), ("data", "float32[]")), "data", coding="F32LE",
        info_types=(SOUNDDEVICE_INFO.msgtype,), stamp_field="header.stamp",
        header_marks="end", rate_from="sounddevice_ros/AudioInfo, one per block"),
    AudioSource(
        "foxglove_raw_audio", "foxglove_msgs/msg/RawAudio",
        (("timestamp", TIME), ("data", "uint8[]"), ("format", "string"),
         ("sample_rate", "uint32"), ("number_of_channels", "uint32")), "data",
        coding_field="format", rate_field="sample_rate", channels_field="number_of_channels",
        stamp_field="timestamp", header_marks="start", rate_from="every message"),
    *(AudioSource(
        "naoqi", "naoqi_bridge_msgs/msg/AudioBuffer",
        (("header.stamp", TIME), ("frequency", "uint16"), (channel_map, "uint8[]"),
         ("data", "int16[]")), "data", coding="S16LE", rate_field="frequency",
        channels_field=channel_map, channels_is_length=True, stamp_field="header.stamp",
        header_marks="end", rate_from=f"every message (frequency, len({channel_map}))")
      for channel_map in ("channelMap", "channel_map")),  # ROS 1, ROS 2 (naoqi_bridge_msgs2)
)

#: Any other message with one numeric sample array (read with ``--audio-topic``).
GENERIC: Final = AudioSource(
    "generic", "", (), "", info_types=tuple(i.msgtype for i in INFO_SOURCES),
    header_marks="start", rate_from="--audio-rate, --audio-channels or an info topic")


@dataclass(frozen=True)
class AudioMatch:
    """A topic's message type read as audio.

    Attributes:
        source: its family (:data:`GENERIC` for a generic one).
        msgtype: the message type.
        samples: path of the sample array (the family's, or the one array found).
        element: the array's element type (``float32``).
        stamp_field: path of a ``header.stamp``-like stamp, or None.
    """

    source: AudioSource
    msgtype: str
    samples: str
    element: str
    stamp_field: str | None

    @property
    def coding(self) -> str | None:
        """The samples' coding from the family or the array's element type (None: bytes of
        a coding named elsewhere)."""
        return self.source.coding or ARRAY_CODINGS.get(self.element)

    def describe(self) -> str:
        """E.g. ``my_pkg/msg/Samples (float32[] data)``."""
        return f"{self.msgtype} ({self.element}[] {self.samples})"


def _spell(node: Any) -> str:
    kind, detail = node
    kind = int(kind)
    if kind == 1:  # BASE: (type name, string bound)
        return str(detail[0])
    if kind == 2:  # NAME: a nested message type
        return str(detail)
    sub, length = detail  # ARRAY (3): fixed length; SEQUENCE (4): variable
    return f"{_spell(sub)}[{length if kind == 3 else ''}]"


def field_types(msgtype: str, defs: FieldDefs, prefix: str = "", depth: int = 0
                ) -> dict[str, str]:
    """Every field path of ``msgtype`` (nested messages opened, not sequences of them) with
    its spelled type: ``{"header": "std_msgs/msg/Header", "header.stamp": ..., ...}``."""
    out: dict[str, str] = {}
    if msgtype not in defs or depth > 8:
        return out
    for name, node in defs[msgtype][1]:
        path = prefix + name
        out[path] = _spell(node)
        if int(node[0]) == 2:
            out.update(field_types(str(node[1]), defs, path + ".", depth + 1))
    return out


def _carries(types: Mapping[str, str], fields: tuple[tuple[str, str], ...]) -> bool:
    return all(types.get(path) == spelled for path, spelled in fields)


def _short(msgtype: str) -> str:
    return msgtype.rsplit("/", 1)[-1]


def match_audio(msgtype: str, defs: FieldDefs | None, *, generic: bool = False
                ) -> AudioMatch | None:
    """How ``msgtype`` is read as audio, or None.

    A family matches its own type, or a type of the same name in another package, when the
    definition carries the family's fields. Without ``defs`` (no definitions at hand) a
    family's own type is taken as it is. ``generic``: else match a definition with exactly
    one variable-length numeric array (nested messages searched, not sequences of them).
    """
    if defs is None or msgtype not in defs:
        for source in AUDIO_SOURCES:
            if source.msgtype == msgtype:
                return AudioMatch(source, msgtype, source.samples,
                                  dict(source.fields)[source.samples][:-2], source.stamp_field)
        return None
    types = field_types(msgtype, defs)
    for source in AUDIO_SOURCES:
        if _short(source.msgtype) == _short(msgtype) and _carries(types, source.fields):
            return AudioMatch(source, msgtype, source.samples, types[source.samples][:-2],
                              source.stamp_field)
    if not generic:
        return None
    arrays = [(p, t[:-2]) for p, t in types.items() if t.endswith("[]") and t[:-2] in ARRAY_CODINGS]
    if len(arrays) != 1:
        return None
    path, element = arrays[0]
    stamp = next((p for p in ("header.stamp", "stamp", "timestamp") if types.get(p) == TIME), None)
    return AudioMatch(GENERIC, msgtype, path, element, stamp)


def match_info(msgtype: str, defs: FieldDefs | None) -> InfoSource | None:
    """The info family of ``msgtype`` (by the same rule as :func:`match_audio`), or None."""
    types = field_types(msgtype, defs) if defs is not None and msgtype in defs else None
    for info in INFO_SOURCES:
        if types is None:
            if info.msgtype == msgtype:
                return info
        elif _short(info.msgtype) == _short(msgtype) and _carries(types, info.fields):
            return info
    return None

"""Which topic plays which role (audio, audio info, camera, force).

Audio and its info topic are found by what their messages hold (:mod:`.audio_sources`: one
entry per recorder family); cameras and force by message type.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from contact_viewer.bag.audio_sources import (
    AUDIO_SOURCES,
    AudioMatch,
    FieldDefs,
    InfoSource,
    match_audio,
    match_info,
)
from contact_viewer.errors import ConfigError

#: The audio families' message types (others are found by their fields).
AUDIO_TYPES = {s.msgtype for s in AUDIO_SOURCES}
IMAGE_TYPES = {"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage"}
WRENCH_TYPES = {"geometry_msgs/msg/WrenchStamped", "geometry_msgs/msg/Wrench"}


@dataclass(frozen=True)
class TopicOverrides:
    """Topics named by the user (``--audio-topic`` etc. or the config file); None = by type."""

    audio: str | None = None
    image: str | None = None
    wrench: str | None = None


@dataclass(frozen=True)
class StreamRoles:
    """The topics chosen for each role.

    Attributes:
        audio: the contact-mic topic, or None.
        audio_info: its AudioInfo topic, or None.
        image: the primary camera (used for pairing windows with frames), or None.
        cameras: every camera topic, primary first (all are shown).
        wrench: the force-torque topic, or None.
        notes: why a choice was made when there were several candidates.
        audio_match: how the audio topic's messages are read (its recorder family), or None.
        info_source: the info topic's family, or None.
    """

    audio: str | None
    audio_info: str | None
    image: str | None
    cameras: tuple[str, ...]
    wrench: str | None
    notes: tuple[str, ...] = field(default=())
    audio_match: AudioMatch | None = None
    info_source: InfoSource | None = None

    @property
    def recorder(self) -> str | None:
        """The audio's recorder family (``audio_common``, ``sounddevice_ros``, ...), or None."""
        return self.audio_match.source.recorder if self.audio_match else None

    def to_dict(self) -> dict[str, object]:
        return {"audio": self.audio, "audio_info": self.audio_info, "image": self.image,
                "cameras": list(self.cameras), "wrench": self.wrench,
                "recorder": self.recorder}


def _camera_rank(topic: str) -> tuple[int, int, str]:
    # Colour cameras before depth / infrared ones, then the shortest (least derived) name.
    lowered = topic.lower()
    depthish = any(k in lowered for k in ("depth", "infra", "ir/"))
    colorish = any(k in lowered for k in ("color", "rgb"))
    return (2 if depthish else 0 if colorish else 1, len(topic), topic)


def _pick(kind: str, candidates: list[str], override: str | None, all_topics: dict[str, str],
          preferred: str, notes: list[str]) -> str | None:
    if override is not None:
        if override not in all_topics:
            raise ConfigError(f"--{kind}-topic {override} is not in the bag; "
                              f"{kind} candidates: {', '.join(candidates) or 'none'}")
        return override
    if not candidates:
        return None
    chosen = preferred if preferred in candidates else sorted(candidates, key=len)[0]
    if len(candidates) > 1:
        notes.append(f"{kind}: chose {chosen} of {', '.join(sorted(candidates))} "
                     f"(use --{kind}-topic to pick another)")
    return chosen


def _audio_override(topic: str, all_topics: dict[str, str], defs: FieldDefs | None,
                    candidates: list[str]) -> AudioMatch:
    if topic not in all_topics:
        raise ConfigError(f"--audio-topic {topic} is not in the bag; "
                          f"audio candidates: {', '.join(candidates) or 'none'}")
    match = match_audio(all_topics[topic], defs, generic=True)
    if match is None:
        raise ConfigError(f"--audio-topic {topic} ({all_topics[topic]}) holds no audio: its "
                          "message is of no recorder family this tool reads and has not "
                          "exactly one numeric sample array")
    return match


def detect_roles(topics: Iterable[tuple[str, str]], overrides: TopicOverrides | None = None,
                 defs: FieldDefs | None = None) -> StreamRoles:
    """Choose topics for each role from (topic, message type) pairs.

    Types use rosbags' ``pkg/msg/Name`` form; ``defs`` are the bag's field definitions
    (rosbags' ``Typestore.fielddefs``), by which audio is found (without them, by type name
    only). An override must name a topic of the bag; ``--audio-topic`` may name any topic
    whose message carries one numeric sample array (``generic``).
    """
    overrides = overrides or TopicOverrides()
    all_topics = dict(topics)
    matches = {t: m for t, m in ((t, match_audio(m, defs)) for t, m in all_topics.items())
               if m is not None}
    infos = {t: i for t, i in ((t, match_info(m, defs)) for t, m in all_topics.items())
             if i is not None}
    by_type = {
        "audio": list(matches),
        "image": sorted((t for t, m in all_topics.items() if m in IMAGE_TYPES), key=_camera_rank),
        "wrench": [t for t, m in all_topics.items() if m in WRENCH_TYPES],
    }
    notes: list[str] = []
    if overrides.audio is not None:
        matches[overrides.audio] = _audio_override(overrides.audio, all_topics, defs,
                                                   by_type["audio"])
    audio = _pick("audio", by_type["audio"], overrides.audio, all_topics, "/audio", notes)
    wrench = _pick("wrench", by_type["wrench"], overrides.wrench, all_topics, "/ft_sensor", notes)
    image = overrides.image
    if image is not None and image not in all_topics:
        raise ConfigError(f"--image-topic {image} is not in the bag; camera candidates: "
                          f"{', '.join(by_type['image']) or 'none'}")
    if image is None and by_type["image"]:
        image = by_type["image"][0]
    cameras = tuple([image] + [t for t in by_type["image"] if t != image]) if image else ()
    match = matches.get(audio) if audio else None
    if audio is None:
        notes += _generic_hint(all_topics, defs, {*by_type["image"], *by_type["wrench"], *infos})
    info = None
    fitting = [t for t, i in infos.items() if match is None or i.msgtype in match.source.info_types]
    if fitting:
        # Prefer the info topic that sits beside the audio topic (/audio -> /audio_info,
        # /mic2/audio -> /mic2/audio_info): same namespace, not merely a common prefix.
        parent = audio.rsplit("/", 1)[0] if audio else None
        near = [t for t in fitting if t.rsplit("/", 1)[0] == parent]
        named = [t for t in near if audio and t == audio + "_info"]
        info = (named or near or fitting)[0]
    return StreamRoles(audio=audio, audio_info=info, image=image, cameras=cameras,
                       wrench=wrench, notes=tuple(notes), audio_match=match,
                       info_source=infos.get(info) if info else None)


def _generic_hint(all_topics: dict[str, str], defs: FieldDefs | None, taken: set[str]
                  ) -> list[str]:
    """A note naming topics that ``--audio-topic`` could read (one numeric array each)."""
    found = [(t, m) for t, m in ((t, match_audio(m, defs, generic=True))
                                 for t, m in sorted(all_topics.items()) if t not in taken)
             if m is not None]
    if not found:
        return []
    named = "; ".join(f"{t}: {m.describe()}" for t, m in found[:3])
    more = f" and {len(found) - 3} more" if len(found) > 3 else ""
    return [f"audio: no topic of a known recorder; these hold one numeric sample array and "
            f"can be read with --audio-topic (and --audio-rate, --audio-channels): {named}{more}"]

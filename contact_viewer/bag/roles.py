"""Which topic plays which role (audio, audio info, camera, force), found by message type."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from contact_viewer.errors import ConfigError

AUDIO_TYPES = {"audio_common_msgs/msg/AudioData", "audio_common_msgs/msg/AudioDataStamped"}
AUDIO_INFO_TYPES = {"audio_common_msgs/msg/AudioInfo"}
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
    """

    audio: str | None
    audio_info: str | None
    image: str | None
    cameras: tuple[str, ...]
    wrench: str | None
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, object]:
        return {"audio": self.audio, "audio_info": self.audio_info, "image": self.image,
                "cameras": list(self.cameras), "wrench": self.wrench}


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


def detect_roles(topics: Iterable[tuple[str, str]], overrides: TopicOverrides | None = None
                 ) -> StreamRoles:
    """Choose topics for each role from (topic, message type) pairs.

    Types use rosbags' ``pkg/msg/Name`` form. An override must name a topic of the bag.
    """
    overrides = overrides or TopicOverrides()
    all_topics = dict(topics)
    by_type = {
        "audio": [t for t, m in all_topics.items() if m in AUDIO_TYPES],
        "info": [t for t, m in all_topics.items() if m in AUDIO_INFO_TYPES],
        "image": sorted((t for t, m in all_topics.items() if m in IMAGE_TYPES), key=_camera_rank),
        "wrench": [t for t, m in all_topics.items() if m in WRENCH_TYPES],
    }
    notes: list[str] = []
    audio = _pick("audio", by_type["audio"], overrides.audio, all_topics, "/audio", notes)
    wrench = _pick("wrench", by_type["wrench"], overrides.wrench, all_topics, "/ft_sensor", notes)
    image = overrides.image
    if image is not None and image not in all_topics:
        raise ConfigError(f"--image-topic {image} is not in the bag; camera candidates: "
                          f"{', '.join(by_type['image']) or 'none'}")
    if image is None and by_type["image"]:
        image = by_type["image"][0]
    cameras = tuple([image] + [t for t in by_type["image"] if t != image]) if image else ()
    info = None
    if by_type["info"]:
        # Prefer the info topic that sits beside the audio topic (/audio -> /audio_info,
        # /mic2/audio -> /mic2/audio_info): same namespace, not merely a common prefix.
        parent = audio.rsplit("/", 1)[0] if audio else None
        near = [t for t in by_type["info"] if t.rsplit("/", 1)[0] == parent]
        info = (near or by_type["info"])[0]
    return StreamRoles(audio=audio, audio_info=info, image=image, cameras=cameras,
                       wrench=wrench, notes=tuple(notes))

"""Bag files through rosbags: what a file is, opening it, recovering it, and what its topics are.

``sniff`` tells a bag from other files by its first bytes; ``discover`` finds the bags in the
paths given (ROS 1 ``.bag``, ROS 2 folders, ``.mcap``, ``.db3``); ``open`` opens one with
rosbags' ``AnyReader`` (clear errors; a damaged ROS 1 bag is re-indexed into a temporary copy
by ``recovery``); ``msgdefs`` registers the audio recorders' message definitions (``msg/``) in
rosbags' type store; ``audio_sources`` is the table of audio recorders and ``roles`` finds the
audio, info, camera and force topics; ``fingerprint`` identifies a bag's bytes (its size and
a BLAKE2b of three 1 MiB samples) for label files and caches. Decoding the messages is
``streams``.
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.bag.audio_sources import AUDIO_SOURCES, AudioSource, match_audio
    from contact_viewer.bag.discover import BAG_SUFFIXES, bag_stem, find_bags, is_ros2_folder
    from contact_viewer.bag.fingerprint import Fingerprint
    from contact_viewer.bag.msgdefs import typestore_with_audio
    from contact_viewer.bag.open import OpenedBag, check_path, open_bag
    from contact_viewer.bag.recovery import RecoveryReport, recover_ros1
    from contact_viewer.bag.roles import StreamRoles, TopicOverrides, detect_roles
    from contact_viewer.bag.sniff import bag_storage
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.bag.audio_sources": ("AUDIO_SOURCES", "AudioSource", "match_audio"),
        "contact_viewer.bag.discover": ("BAG_SUFFIXES", "bag_stem", "find_bags", "is_ros2_folder"),
        "contact_viewer.bag.fingerprint": ("Fingerprint",),
        "contact_viewer.bag.msgdefs": ("typestore_with_audio",),
        "contact_viewer.bag.open": ("OpenedBag", "check_path", "open_bag"),
        "contact_viewer.bag.recovery": ("RecoveryReport", "recover_ros1"),
        "contact_viewer.bag.roles": ("StreamRoles", "TopicOverrides", "detect_roles"),
        "contact_viewer.bag.sniff": ("bag_storage",),
    })

__all__ = [
    "AUDIO_SOURCES",
    "BAG_SUFFIXES",
    "AudioSource",
    "Fingerprint",
    "OpenedBag",
    "RecoveryReport",
    "StreamRoles",
    "TopicOverrides",
    "bag_stem",
    "bag_storage",
    "check_path",
    "detect_roles",
    "find_bags",
    "is_ros2_folder",
    "match_audio",
    "open_bag",
    "recover_ros1",
    "typestore_with_audio",
]

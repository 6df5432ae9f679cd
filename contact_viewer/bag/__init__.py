"""Reading ROS 1 / ROS 2 bags through rosbags: opening, recovery, stream roles, fingerprints."""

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

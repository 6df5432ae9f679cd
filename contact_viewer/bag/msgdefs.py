"""Message definitions of ``audio_common_msgs`` and a typestore that knows them.

rosbags ships the standard ROS types (``std_msgs``, ``sensor_msgs``, ``geometry_msgs``) but
not ``audio_common_msgs``. The texts below are the definitions that ``audio_common``
recorders embed in ROS 1 bags; their ROS 1 md5 sums are the canonical ones
(:data:`CANONICAL_MD5`), so bags written with :func:`typestore_with_audio` look like real
recordings. The bag reader also uses this typestore as the fallback for ROS 2 bags that do
not embed their definitions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from contact_viewer.errors import check_parameters

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "AUDIO_DATA",
    "AUDIO_DATA_STAMPED",
    "AUDIO_INFO",
    "AUDIO_MSGDEFS",
    "CANONICAL_MD5",
    "typestore_with_audio",
]

#: ``audio_common_msgs/msg/AudioData``: raw interleaved sample bytes.
AUDIO_DATA: Final = "audio_common_msgs/msg/AudioData"
#: ``audio_common_msgs/msg/AudioDataStamped``: a header plus an AudioData.
AUDIO_DATA_STAMPED: Final = "audio_common_msgs/msg/AudioDataStamped"
#: ``audio_common_msgs/msg/AudioInfo``: channels, sample rate (Hz), sample format, coding.
AUDIO_INFO: Final = "audio_common_msgs/msg/AudioInfo"

#: Message definition text (ROS ``.msg`` syntax) of each type, keyed by type name.
AUDIO_MSGDEFS: Final[dict[str, str]] = {
    AUDIO_DATA: "uint8[] data\n",
    AUDIO_DATA_STAMPED: "std_msgs/Header header\naudio_common_msgs/AudioData audio\n",
    AUDIO_INFO: (
        "uint8 channels\n"
        "uint32 sample_rate\n"
        "string sample_format\n"
        "uint32 bitrate\n"
        "string coding_format\n"
    ),
}

#: md5 sums that ROS 1 recordings made with ``audio_common`` carry for these types.
CANONICAL_MD5: Final[dict[str, str]] = {
    AUDIO_DATA: "f43a8e1b362b75baa741461b46adc7e0",
    AUDIO_DATA_STAMPED: "3cdd84a06846af0dca4d0434908f9d96",
    AUDIO_INFO: "9413d9b7029680d3b1db6ed0ae535f88",
}


def typestore_with_audio(ros_version: int) -> Typestore:
    """Return a fresh rosbags typestore with the ``audio_common_msgs`` types registered.

    Args:
        ros_version: 1 for a ``ROS1_NOETIC`` store, 2 for a ``ROS2_HUMBLE`` store.

    Returns:
        A new typestore (not shared: registering more types in it affects no other caller).

    Raises:
        ParameterError: ``ros_version`` is neither 1 nor 2.
    """
    if ros_version == 1:
        store = get_typestore(Stores.ROS1_NOETIC)
    else:
        check_parameters([("ros_version", ros_version, ros_version == 2, "1 or 2")])
        store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in AUDIO_MSGDEFS.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store

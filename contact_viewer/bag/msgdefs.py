"""Message definitions of the audio recorders in the field, and a typestore that knows them.

rosbags ships the standard ROS types (``std_msgs``, ``sensor_msgs``, ``geometry_msgs``) but
none of the audio packages. This module registers:

* ``audio_common_msgs`` AudioData / AudioDataStamped / AudioInfo (:data:`AUDIO_MSGDEFS`): the
  texts ``audio_common`` recorders embed in ROS 1 bags; their ROS 1 md5 sums are the canonical
  ones (:data:`CANONICAL_MD5`).
* ``sounddevice_ros`` AudioData / AudioInfo, ``foxglove_msgs`` RawAudio and
  ``naoqi_bridge_msgs`` AudioBuffer, read from the ``.msg`` files shipped in ``bag/msg/``
  (package data), each copied byte for byte, comments included, from its package's source:

  ==================================================  ========================================
  file (under ``contact_viewer/bag/msg/``)            copied from (GitHub repo @ commit: path)
  ==================================================  ========================================
  ``sounddevice_ros/AudioData.msg``                   firephinx/sounddevice_ros @ 38d0845:
                                                      ``msg/AudioData.msg``
  ``sounddevice_ros/AudioInfo.msg``                   firephinx/sounddevice_ros @ 38d0845:
                                                      ``msg/AudioInfo.msg``
  ``foxglove_msgs/ros1/RawAudio.msg``                 foxglove/foxglove-sdk @ ca8a1ce:
                                                      ``ros/src/foxglove_msgs/ros1/RawAudio.msg``
  ``foxglove_msgs/ros2/RawAudio.msg``                 foxglove/foxglove-sdk @ ca8a1ce:
                                                      ``ros/src/foxglove_msgs/ros2/RawAudio.msg``
  ``naoqi_bridge_msgs/ros1/AudioBuffer.msg``          ros-naoqi/naoqi_bridge_msgs @ ec254a9:
                                                      ``msg/AudioBuffer.msg``
  ``naoqi_bridge_msgs/ros2/AudioBuffer.msg``          ros-naoqi/naoqi_bridge_msgs2 @ f345491:
                                                      ``msg/AudioBuffer.msg``
  ``std_msgs/ros1/Header.msg``                        ros/std_msgs @ f3554d4 (kinetic-devel):
                                                      ``msg/Header.msg``
  ``std_msgs/ros2/Header.msg``                        ros2/common_interfaces @ c0c0bc5:
                                                      ``std_msgs/msg/Header.msg``
  ``builtin_interfaces/Time.msg``                     ros2/rcl_interfaces @ f6b3741:
                                                      ``builtin_interfaces/msg/Time.msg``
  ==================================================  ========================================

  The last three are not registered (rosbags knows them); they are the dependencies' texts a
  recorder embeds after its own.

  ``sounddevice_ros`` is a ROS 1 package; its texts serve ROS 2 as well (``Header`` resolves
  to ``std_msgs/msg/Header``). The ROS 1 and ROS 2 texts of the others differ: RawAudio's
  ``time timestamp`` vs ``builtin_interfaces/Time timestamp``, AudioBuffer's ``channelMap``
  (ROS 1) vs ``channel_map`` (ROS 2).

ROS 1 md5 sums and ROS 2 RIHS01 hashes are computed by rosbags from these texts, so they are
what recordings made with the packages carry. :func:`connection_definition` gives the
definition text a recorder embeds in a bag, laid out as ``rosbag record`` (genmsg's
``compute_full_text``) and ``ros2 bag record`` (rosbag2's ``LocalMessageDefinitionSource``)
lay it out: the type's own ``.msg`` text verbatim, then each dependency's. The bag reader also
uses :func:`typestore_with_audio` as the fallback for ROS 2 bags that do not embed their
definitions.
"""

from __future__ import annotations

from importlib import resources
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
    "FOXGLOVE_RAW_AUDIO",
    "MSG_FILES",
    "NAOQI_AUDIO_BUFFER",
    "SOUNDDEVICE_AUDIO_DATA",
    "SOUNDDEVICE_AUDIO_INFO",
    "connection_definition",
    "msg_text",
    "register_msg_texts",
    "typestore_with_audio",
]

#: ``audio_common_msgs/msg/AudioData``: raw interleaved sample bytes.
AUDIO_DATA: Final = "audio_common_msgs/msg/AudioData"
#: ``audio_common_msgs/msg/AudioDataStamped``: a header plus an AudioData.
AUDIO_DATA_STAMPED: Final = "audio_common_msgs/msg/AudioDataStamped"
#: ``audio_common_msgs/msg/AudioInfo``: channels, sample rate (Hz), sample format, coding.
AUDIO_INFO: Final = "audio_common_msgs/msg/AudioInfo"
#: ``sounddevice_ros/msg/AudioData``: a header and the block's interleaved ``float32[] data``.
SOUNDDEVICE_AUDIO_DATA: Final = "sounddevice_ros/msg/AudioData"
#: ``sounddevice_ros/msg/AudioInfo``: header, ``num_channels``, ``sample_rate`` (Hz), the WAV
#: ``subtype``; published with every block.
SOUNDDEVICE_AUDIO_INFO: Final = "sounddevice_ros/msg/AudioInfo"
#: ``foxglove_msgs/msg/RawAudio``: ``timestamp`` (first sample), ``uint8[] data`` (interleaved
#: little-endian), ``format`` (``"pcm-s16"``), ``sample_rate`` (Hz), ``number_of_channels``.
FOXGLOVE_RAW_AUDIO: Final = "foxglove_msgs/msg/RawAudio"
#: ``naoqi_bridge_msgs/msg/AudioBuffer``: header, ``frequency`` (Hz), the channel map
#: (``channelMap`` in ROS 1, ``channel_map`` in ROS 2), interleaved ``int16[] data``.
NAOQI_AUDIO_BUFFER: Final = "naoqi_bridge_msgs/msg/AudioBuffer"

#: Message definition text (ROS ``.msg`` syntax) of each ``audio_common_msgs`` type.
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

#: The shipped ``.msg`` file of each type, per ROS version (paths under ``bag/msg/``).
MSG_FILES: Final[dict[str, dict[int, str]]] = {
    SOUNDDEVICE_AUDIO_DATA: {1: "sounddevice_ros/AudioData.msg", 2: "sounddevice_ros/AudioData.msg"},
    SOUNDDEVICE_AUDIO_INFO: {1: "sounddevice_ros/AudioInfo.msg", 2: "sounddevice_ros/AudioInfo.msg"},
    FOXGLOVE_RAW_AUDIO: {1: "foxglove_msgs/ros1/RawAudio.msg", 2: "foxglove_msgs/ros2/RawAudio.msg"},
    NAOQI_AUDIO_BUFFER: {
        1: "naoqi_bridge_msgs/ros1/AudioBuffer.msg",
        2: "naoqi_bridge_msgs/ros2/AudioBuffer.msg",
    },
}

#: The verbatim texts of the dependencies, by the name a definition gives them, per ROS version.
_DEPENDENCY_FILES: Final[dict[tuple[str, int], str]] = {
    ("std_msgs/Header", 1): "std_msgs/ros1/Header.msg",
    ("std_msgs/Header", 2): "std_msgs/ros2/Header.msg",
    ("builtin_interfaces/Time", 2): "builtin_interfaces/Time.msg",
}
#: The line rosbags and ROS put between a definition and each of its dependencies.
_SEPARATOR: Final = "=" * 80 + "\n"


def _shipped(relative: str) -> str:
    path = resources.files("contact_viewer.bag").joinpath("msg", *relative.split("/"))
    return path.read_text(encoding="utf-8")


def msg_text(msgtype: str, ros_version: int) -> str:
    """The verbatim ``.msg`` text of ``msgtype`` (a key of :data:`MSG_FILES`) for ROS 1 or 2.

    Raises:
        KeyError: ``msgtype`` has no shipped ``.msg`` file.
    """
    return _shipped(MSG_FILES[msgtype][ros_version])


def register_msg_texts(store: Typestore, texts: dict[str, str]) -> None:
    """Register every ``type name -> .msg text`` of ``texts`` in ``store``."""
    types = {}
    for name, text in texts.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)


def typestore_with_audio(ros_version: int) -> Typestore:
    """Return a fresh rosbags typestore with every known audio type registered.

    ``audio_common_msgs`` AudioData / AudioDataStamped / AudioInfo, ``sounddevice_ros``
    AudioData / AudioInfo, ``foxglove_msgs`` RawAudio and ``naoqi_bridge_msgs`` AudioBuffer
    (the texts of ``ros_version``).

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
    texts = dict(AUDIO_MSGDEFS)
    texts.update({name: msg_text(name, ros_version) for name in MSG_FILES})
    register_msg_texts(store, texts)
    return store


def connection_definition(
    store: Typestore, msgtype: str, text: str, ros_version: int
) -> tuple[str, str]:
    """The definition a recorder embeds for ``msgtype`` in a bag, and its hash.

    The text is ``text`` (the type's own ``.msg`` file, verbatim, comments included) followed
    by each dependency (the ones rosbags finds, in its order): an 80-``=`` line, ``MSG:
    pkg/Name``, the dependency's own ``.msg`` text (shipped for ``std_msgs/Header`` and
    ``builtin_interfaces/Time``, else as rosbags writes it). ROS 1 as genmsg's
    ``compute_full_text`` joins them (a newline after each text, the last one dropped), ROS 2
    as rosbag2's ``LocalMessageDefinitionSource`` does (a newline before each separator).

    Args:
        store: a typestore in which ``msgtype`` is registered (from ``text``).
        msgtype: the type name, ``pkg/msg/Name``.
        text: its ``.msg`` text.
        ros_version: 1 (the hash is the ROS 1 md5 sum) or 2 (the RIHS01 hash).

    Returns:
        ``(definition, md5sum)`` for ROS 1, ``(definition, rihs01)`` for ROS 2.
    """
    generated, md5 = store.generate_msgdef(msgtype, ros_version=ros_version)
    deps = []
    for section in generated.split(_SEPARATOR)[1:]:
        head, _, body = section.partition("\n")
        name = head.removeprefix("MSG: ")
        shipped = _DEPENDENCY_FILES.get((name, ros_version))
        deps.append((name, body if shipped is None else _shipped(shipped)))
    if ros_version == 1:
        definition = (text + "\n" + "".join(f"{_SEPARATOR}MSG: {name}\n{body}\n"
                                            for name, body in deps))[:-1]
    else:
        definition = text + "".join(f"\n{_SEPARATOR}MSG: {name}\n{body}" for name, body in deps)
    return definition, (md5 if ros_version == 1 else store.hash_rihs01(msgtype))

"""contact_viewer.bag.msgdefs: the typestore knows every recorder's audio types in both ROS
versions, read from the shipped ``.msg`` files, and a connection's definition is the verbatim
text followed by its dependencies."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from contact_viewer.bag.msgdefs import (
    AUDIO_MSGDEFS,
    FOXGLOVE_RAW_AUDIO,
    MSG_FILES,
    NAOQI_AUDIO_BUFFER,
    SOUNDDEVICE_AUDIO_DATA,
    SOUNDDEVICE_AUDIO_INFO,
    connection_definition,
    msg_text,
    typestore_with_audio,
)
from contact_viewer.errors import ParameterError


def test_the_type_names_are_in_rosbags_form() -> None:
    assert (SOUNDDEVICE_AUDIO_DATA, SOUNDDEVICE_AUDIO_INFO, FOXGLOVE_RAW_AUDIO,
            NAOQI_AUDIO_BUFFER) == (
        "sounddevice_ros/msg/AudioData", "sounddevice_ros/msg/AudioInfo",
        "foxglove_msgs/msg/RawAudio", "naoqi_bridge_msgs/msg/AudioBuffer")
    assert set(MSG_FILES) == {SOUNDDEVICE_AUDIO_DATA, SOUNDDEVICE_AUDIO_INFO,
                              FOXGLOVE_RAW_AUDIO, NAOQI_AUDIO_BUFFER}


@pytest.mark.parametrize("ros_version", [1, 2])
def test_every_audio_type_is_registered_with_its_fields(ros_version: int) -> None:
    store = typestore_with_audio(ros_version)
    assert set(AUDIO_MSGDEFS) | set(MSG_FILES) <= set(store.types)
    fields = {name: [f[0] for f in store.fielddefs[name][1]] for name in MSG_FILES}
    assert fields[SOUNDDEVICE_AUDIO_DATA] == ["header", "data"]
    assert fields[SOUNDDEVICE_AUDIO_INFO] == ["header", "num_channels", "sample_rate", "subtype"]
    assert fields[FOXGLOVE_RAW_AUDIO] == ["timestamp", "data", "format", "sample_rate",
                                          "number_of_channels"]
    channel_map = "channelMap" if ros_version == 1 else "channel_map"
    assert fields[NAOQI_AUDIO_BUFFER] == ["header", "frequency", channel_map, "data"]


@pytest.mark.parametrize("ros_version", [1, 2])
def test_a_sounddevice_block_round_trips_as_float32(ros_version: int) -> None:
    store = typestore_with_audio(ros_version)
    t = store.types
    header: dict[str, Any] = {"stamp": t["builtin_interfaces/msg/Time"](sec=5, nanosec=7),
                              "frame_id": ""}
    if ros_version == 1:
        header["seq"] = 3
    samples = np.array([0.25, -0.5, 1.0, 0.0], dtype=np.float32)
    msg = t[SOUNDDEVICE_AUDIO_DATA](header=t["std_msgs/msg/Header"](**header), data=samples)
    if ros_version == 1:
        raw = store.serialize_ros1(msg, SOUNDDEVICE_AUDIO_DATA)
        back: Any = store.deserialize_ros1(raw, SOUNDDEVICE_AUDIO_DATA)
    else:
        raw = store.serialize_cdr(msg, SOUNDDEVICE_AUDIO_DATA)
        back = store.deserialize_cdr(raw, SOUNDDEVICE_AUDIO_DATA)
    np.testing.assert_array_equal(back.data, samples)
    assert back.data.dtype == np.float32 and back.header.stamp.nanosec == 7


SEPARATOR = "=" * 80 + "\n"


def test_a_ros1_definition_is_laid_out_as_rosbag_record_does() -> None:
    # genmsg's compute_full_text: the text, a newline, each dependency's separator, name, text
    # and a newline, the last newline dropped (std_msgs/Header.msg ends with one already).
    store = typestore_with_audio(1)
    text = msg_text(NAOQI_AUDIO_BUFFER, 1)
    definition, md5 = connection_definition(store, NAOQI_AUDIO_BUFFER, text, 1)
    own, header = definition.split(SEPARATOR)
    assert own == text + "\n" and "# channel order of the current buffer\n" in own
    assert header.startswith("MSG: std_msgs/Header\n# Standard metadata for higher-level")
    assert header.endswith("uint32 seq\n#Two-integer timestamp that is expressed as:\n"
                           "# * stamp.sec: seconds (stamp_secs) since epoch (in Python the "
                           "variable is called 'secs')\n# * stamp.nsec: nanoseconds since "
                           "stamp_secs (in Python the variable is called 'nsecs')\n# "
                           "time-handling sugar is provided by the client library\ntime stamp"
                           "\n#Frame this data is associated with\nstring frame_id\n")
    assert md5 == store.generate_msgdef(NAOQI_AUDIO_BUFFER)[1]
    # A type without dependencies embeds its text alone.
    raw = msg_text(FOXGLOVE_RAW_AUDIO, 1)
    assert connection_definition(store, FOXGLOVE_RAW_AUDIO, raw, 1)[0] == raw


def test_a_ros2_definition_is_laid_out_as_ros2_bag_record_does() -> None:
    # rosbag2's LocalMessageDefinitionSource: the text, then for each dependency (depth first)
    # a newline, the separator, "MSG: name", its text.
    store = typestore_with_audio(2)
    text = msg_text(NAOQI_AUDIO_BUFFER, 2)
    definition, rihs = connection_definition(store, NAOQI_AUDIO_BUFFER, text, 2)
    own, header, time = definition.split(SEPARATOR)
    assert own == text + "\n"
    assert header.startswith("MSG: std_msgs/Header\n# Standard metadata")
    assert header.endswith("builtin_interfaces/Time stamp\n\n# Transform frame with which this "
                           "data is associated.\nstring frame_id\n\n")
    assert time.startswith("MSG: builtin_interfaces/Time\n# This message communicates ROS Time")
    assert time.endswith("uint32 nanosec\n")
    assert rihs == store.hash_rihs01(NAOQI_AUDIO_BUFFER) and rihs.startswith("RIHS01_")


def test_unknown_ros_version_is_a_parameter_error() -> None:
    with pytest.raises(ParameterError, match="ros_version"):
        typestore_with_audio(3)

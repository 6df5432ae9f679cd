"""FieldReader reads what rosbags' deserialize reads, ROS 1 and CDR, alignment included."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from rosbags.typesys import get_types_from_msg

from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.streams.rawmsg import FieldReader, Unreadable

#: A string before a float64 (CDR pads to 8), a sequence of messages before the samples,
#: fixed arrays, a bool and a uint16 before a uint8 sequence.
ODD = ("std_msgs/Header header\nstring label\nfloat64 gain\nbool on\n"
       "geometry_msgs/Vector3[] axes\nint16[3] fixed\nuint16 rate\nfloat64[] samples\n"
       "uint8 after")


def _store(ros_version: int) -> Any:
    store = typestore_with_audio(ros_version)
    store.register(get_types_from_msg(ODD, "lab_msgs/msg/Odd"))
    return store


def _header(store: Any, ros_version: int, frame: str) -> Any:
    stamp = store.types["builtin_interfaces/msg/Time"](sec=1_700_000_001, nanosec=123_456_789)
    extra = {"seq": 9} if ros_version == 1 else {}
    return store.types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **extra)


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("frame", ["", "m", "mic12"])  # every CDR padding after the string
def test_fields_match_deserialize(ros_version: int, frame: str) -> None:
    store = _store(ros_version)
    t = store.types
    ser = store.serialize_ros1 if ros_version == 1 else store.serialize_cdr
    de = store.deserialize_ros1 if ros_version == 1 else store.deserialize_cdr
    vec = t["geometry_msgs/msg/Vector3"]
    samples = np.linspace(-1, 1, 7)
    odd = t["lab_msgs/msg/Odd"](header=_header(store, ros_version, frame), label=frame * 3,
                                gain=0.25, on=True, axes=[vec(x=1.0, y=2.0, z=3.0)] * 2,
                                fixed=np.array([1, 2, 3], np.int16), rate=48000,
                                samples=samples, after=7)
    raw = ser(odd, "lab_msgs/msg/Odd")
    reader = FieldReader("lab_msgs/msg/Odd", store.fielddefs,
                         ["header.stamp.sec", "header.stamp.nanosec", "label", "gain", "rate",
                          "samples", "after"], ros_version == 2)
    got = reader.read(raw)
    back = de(raw, "lab_msgs/msg/Odd")
    assert got is not None
    assert (got["header.stamp.sec"], got["header.stamp.nanosec"]) == (1_700_000_001, 123_456_789)
    assert (got["label"], got["gain"], got["rate"], got["after"]) == (
        back.label, back.gain, back.rate, back.after)
    np.testing.assert_array_equal(np.frombuffer(got["samples"], "<f8"), back.samples)

    info = t["sounddevice_ros/msg/AudioInfo"](header=_header(store, ros_version, frame),
                                             num_channels=2, sample_rate=44100, subtype="PCM_24")
    got = FieldReader("sounddevice_ros/msg/AudioInfo", store.fielddefs,
                      ["sample_rate", "num_channels"], ros_version == 2).read(
        ser(info, "sounddevice_ros/msg/AudioInfo"))
    assert got == {"sample_rate": 44100, "num_channels": 2}


def test_a_short_payload_or_big_endian_cdr_gives_none() -> None:
    store = _store(2)
    t = store.types
    msg = t["sounddevice_ros/msg/AudioData"](header=_header(store, 2, "x"),
                                             data=np.ones(64, np.float32))
    raw = bytes(store.serialize_cdr(msg, "sounddevice_ros/msg/AudioData"))
    reader = FieldReader("sounddevice_ros/msg/AudioData", store.fielddefs, ["data"], True)
    assert reader.read(raw) is not None
    assert reader.read(raw[:-4]) is None
    assert reader.read(b"\x00\x00" + raw[2:]) is None  # CDR_BE: rosbags deserializes it


def test_unknown_fields_and_types_are_unreadable() -> None:
    store = _store(1)
    with pytest.raises(Unreadable, match="no field nope"):
        FieldReader("sounddevice_ros/msg/AudioData", store.fielddefs, ["nope"], False)
    with pytest.raises(Unreadable, match="no definition"):
        FieldReader("lab_msgs/msg/Missing", store.fielddefs, ["data"], False)

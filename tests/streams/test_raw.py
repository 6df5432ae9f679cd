"""The raw-bytes parsers agree with rosbags' deserialize on real ROS 1 and ROS 2 bags."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.streams.raw import header_stamp_ns, wrench_values
from contact_viewer.synthetic import BagTruth


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("stamped", [True, False])
def test_wrench_and_header_parsers_match_rosbags(make_bag: Callable[..., BagTruth],
                                                 ros_version: int, stamped: bool) -> None:
    truth = make_bag(ros_version=ros_version, wrench_stamped=stamped, duration_s=1.0,
                     contacts=((0.2, 0.6),), width=32, height=24, header_offset_ns=1234)
    n_wrench = n_images = 0
    with AnyReader([truth.path], default_typestore=typestore_with_audio(2)) as reader:
        for conn, _, raw in reader.messages():
            if "Wrench" in conn.msgtype:
                msg = reader.deserialize(raw, conn.msgtype)
                w = getattr(msg, "wrench", msg)
                parsed = wrench_values(raw, reader.is2, conn.msgtype.endswith("Stamped"))
                assert parsed is not None
                stamp, values = parsed
                assert values == (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                                  w.torque.z)
                if stamped:
                    assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                else:
                    assert stamp is None
                n_wrench += 1
            elif "Image" in conn.msgtype:
                msg = reader.deserialize(raw, conn.msgtype)
                expected = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                assert header_stamp_ns(raw, reader.is2) == expected
                n_images += 1
    assert n_wrench == truth.n_wrench and n_images == truth.image_times_ns.size


def test_unknown_layouts_are_refused_not_misread() -> None:
    assert wrench_values(b"\x01\x00\x00\x00" + bytes(60), True, False) is None  # big-endian CDR
    assert wrench_values(b"short", False, False) is None
    assert header_stamp_ns(b"\x00\x01", True) is None

"""The raw-bytes parsers agree with rosbags' deserialize on real ROS 1 and ROS 2 bags."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.streams.raw import WrenchCollector, header_stamp_ns, wrench_values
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


def _wrench_messages(ros_version: int, frame_ids: list[str]
                     ) -> list[tuple[bytes, tuple[int, tuple[float, ...]]]]:
    """Serialized WrenchStamped messages (by rosbags) and their (stamp ns, values)."""
    store = typestore_with_audio(ros_version)
    ws, w, v3 = (store.types[f"geometry_msgs/msg/{n}"] for n in ("WrenchStamped", "Wrench", "Vector3"))
    header, time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    out = []
    for i, frame_id in enumerate(frame_ids):
        values = tuple(float(i * 6 + k) + 0.25 for k in range(6))
        kwargs = {"stamp": time(sec=100 + i, nanosec=1000 * i), "frame_id": frame_id}
        if ros_version == 1:
            kwargs["seq"] = i
        msg = ws(header=header(**kwargs), wrench=w(force=v3(*values[:3]), torque=v3(*values[3:])))
        raw = (store.serialize_ros1(msg, ws.__msgtype__) if ros_version == 1
               else store.serialize_cdr(msg, ws.__msgtype__))
        out.append((bytes(raw), ((100 + i) * 10**9 + 1000 * i, values)))
    return out


@pytest.mark.parametrize("ros_version", [1, 2])
def test_the_collector_parses_blocks_of_one_layout_and_of_mixed_ones_alike(ros_version: int) -> None:
    # 10 of one layout (two whole blocks of 4 and a part), then frame ids of other lengths.
    ids = ["ft"] * 10 + ["wrist_ft", "", "a_long_frame_name", "ft"]
    messages = _wrench_messages(ros_version, ids)
    fallback_calls: list[bytes] = []

    def fallback(raw: bytes) -> tuple[int | None, tuple[float, ...]]:
        fallback_calls.append(raw)
        raise AssertionError("the layouts here are all readable")

    one = WrenchCollector(ros_version == 2, True, fallback, block=4)
    for i, (raw, _) in enumerate(messages):
        one.add(raw, 5000 + i)
    # the same messages handed over in runs of 3, 1, 7 and 3 (chunks: ``add_many``)
    many = WrenchCollector(ros_version == 2, True, fallback, block=4)
    for lo, hi in ((0, 3), (3, 4), (4, 11), (11, 14)):
        run = [raw for raw, _ in messages[lo:hi]]
        many.add_many(b"".join(run), np.array([len(r) for r in run], np.int64),
                      np.arange(5000 + lo, 5000 + hi, dtype=np.int64))
    for collector in (one, many):
        recv, stamps, values = collector.arrays()
        assert recv.tolist() == [5000 + i for i in range(len(ids))]
        assert stamps is not None and stamps.tolist() == [s for _, (s, _) in messages]
        assert [tuple(row) for row in values.tolist()] == [v for _, (_, v) in messages]
    assert not fallback_calls


def test_the_collector_hands_an_unreadable_message_to_its_fallback() -> None:
    (good, (stamp, values)), = _wrench_messages(2, ["ft"])
    big_endian = b"\x00\x00" + good[2:]  # CDR_BE: these parsers refuse it

    def fallback(raw: bytes) -> tuple[int | None, tuple[float, ...]]:
        assert raw == big_endian
        return 7, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)

    collector = WrenchCollector(True, True, fallback)
    collector.add(good, 1)
    collector.add(big_endian, 2)
    _, stamps, out = collector.arrays()
    assert stamps is not None and stamps.tolist() == [stamp, 7]
    assert [tuple(r) for r in out.tolist()] == [values, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)]

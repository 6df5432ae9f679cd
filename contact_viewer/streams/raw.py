"""Reading a few fields straight from serialized ROS messages, without deserializing.

rosbags' ``deserialize`` costs 6-25 µs a message; a bag holds ~3,750 wrench messages every
15 s, and the camera's header stamps are needed even when frames are not decoded. These
parsers read only the fixed-layout fields (ROS 1 serialization, or little-endian CDR with its
4-byte encapsulation header) and return None for anything else, so the caller can fall back
to ``deserialize``. tests/streams/test_raw.py checks them against rosbags.
"""

from __future__ import annotations

import struct

from contact_viewer.units import NS_PER_S

_U32 = struct.Struct("<I")
_STAMP1 = struct.Struct("<II")  # ROS 1 time: secs, nsecs (after the uint32 seq)
_STAMP2 = struct.Struct("<iI")  # ROS 2 builtin_interfaces/Time: sec, nanosec
_SIX = struct.Struct("<6d")
_CDR_LE = (b"\x00\x01", b"\x00\x03")  # CDR_LE and PL_CDR_LE encapsulation ids


def _header_end(raw: bytes | memoryview, is2: bool) -> tuple[int, int] | None:
    """(stamp in ns, offset just after std_msgs/Header) or None if the layout is unknown."""
    try:
        if is2:
            if bytes(raw[:2]) not in _CDR_LE:
                return None
            sec, nsec = _STAMP2.unpack_from(raw, 4)
            (length,) = _U32.unpack_from(raw, 12)
            return sec * NS_PER_S + nsec, 16 + length
        sec, nsec = _STAMP1.unpack_from(raw, 4)
        (length,) = _U32.unpack_from(raw, 12)
        return sec * NS_PER_S + nsec, 16 + length
    except struct.error:
        return None


def header_stamp_ns(raw: bytes | memoryview, is2: bool) -> int | None:
    """The ``header.stamp`` of a message whose first field is a std_msgs/Header, in ns."""
    parsed = _header_end(raw, is2)
    return parsed[0] if parsed else None


def wrench_values(raw: bytes | memoryview, is2: bool, stamped: bool
                  ) -> tuple[int | None, tuple[float, ...]] | None:
    """(header stamp ns or None, (fx, fy, fz, tx, ty, tz)) of a Wrench / WrenchStamped message."""
    try:
        if stamped:
            parsed = _header_end(raw, is2)
            if parsed is None:
                return None
            stamp, offset = parsed
        else:
            if is2 and bytes(raw[:2]) not in _CDR_LE:
                return None
            stamp, offset = None, 4 if is2 else 0
        if is2:
            offset = 4 + (-(offset - 4) % 8) + (offset - 4)  # align float64 to 8, after encap
        values = _SIX.unpack_from(raw, offset)
    except struct.error:
        return None
    return stamp, values

"""Reading a few fields straight from serialized ROS messages, without deserializing.

rosbags' ``deserialize`` costs 6-25 µs a message; a bag holds ~3,750 wrench messages every
15 s, and the camera's header stamps are needed even when frames are not decoded. These
parsers read only the fixed-layout fields (ROS 1 serialization, or little-endian CDR with its
4-byte encapsulation header) and return None for anything else, so the caller can fall back
to ``deserialize``. tests/streams/test_raw.py checks them against rosbags.
"""

from __future__ import annotations

import struct
from array import array
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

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


def _wrench_layout(raw: bytes | memoryview, is2: bool, stamped: bool
                   ) -> tuple[int | None, int] | None:
    """(header stamp ns or None, offset of the six float64) of a Wrench / WrenchStamped
    message, or None if the layout is unknown."""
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
    return stamp, offset


def wrench_values(raw: bytes | memoryview, is2: bool, stamped: bool
                  ) -> tuple[int | None, tuple[float, ...]] | None:
    """(header stamp ns or None, (fx, fy, fz, tx, ty, tz)) of a Wrench / WrenchStamped message."""
    layout = _wrench_layout(raw, is2, stamped)
    if layout is None:
        return None
    stamp, offset = layout
    try:
        values = _SIX.unpack_from(raw, offset)
    except struct.error:
        return None
    return stamp, values


#: Parses a message rosbags' way when :func:`wrench_values` cannot:
#: (header stamp ns or None, the six values).
WrenchFallback = Callable[[bytes], tuple[int | None, tuple[float, ...]]]


class WrenchCollector:
    """The Wrench / WrenchStamped messages of one topic, parsed ``block`` messages at a time.

    Each message's bytes are appended to one buffer as it is read (~0.1 µs); a block whose
    messages share one layout (same size and ``frame_id`` length: a recorder's) is parsed
    with numpy at once, where parsing each message cost ~3 µs (2.7 s of an hour at 250 Hz,
    on the one thread that reads the bag). A block that does not share one is parsed message
    by message (:func:`wrench_values`, else ``fallback``). Memory: the parsed arrays (8 bytes
    a value) and at most one block of bytes.

    Args:
        is2: CDR (ROS 2) instead of ROS 1 serialization.
        stamped: WrenchStamped (a std_msgs/Header first) rather than Wrench.
        fallback: parses one message another way (rosbags' ``deserialize``).
        block: messages parsed at once.
    """

    def __init__(self, is2: bool, stamped: bool, fallback: WrenchFallback,
                 block: int = 4096) -> None:
        self.is2, self.stamped, self.fallback, self.block = is2, stamped, fallback, block
        self._buf = bytearray()
        self._sizes = array("I")
        self._recv = array("q")
        #: Receive times (ns), header stamps (ns; WrenchStamped only) and the values
        #: (fx, fy, fz, tx, ty, tz per message) of the messages parsed so far.
        self.recv_ns = array("q")
        self.stamp_ns = array("q")
        self.values = array("d")

    def add(self, raw: bytes | memoryview, t_ns: int) -> None:
        """One message's bytes and its receive time (ns)."""
        self._buf += raw
        self._sizes.append(len(raw))
        self._recv.append(t_ns)
        if len(self._sizes) >= self.block:
            self.parse()

    def add_many(self, data: bytes, sizes: npt.NDArray[np.int64],
                 t_ns: npt.NDArray[np.int64]) -> None:
        """Several messages at once: their bytes joined, each one's size and receive time
        (ns); parsed as one block (``bag.ros1_messages`` hands a chunk's at a time)."""
        self._buf += data
        self._sizes.frombytes(np.asarray(sizes, np.uint32).tobytes())
        self._recv.frombytes(np.asarray(t_ns, np.int64).tobytes())
        if len(self._sizes) >= self.block:
            self.parse()

    def __len__(self) -> int:
        return len(self.recv_ns) + len(self._recv)

    def parse(self) -> None:
        """Parse the messages collected since the last call."""
        if not self._sizes:
            return
        if not self._parse_uniform():
            self._parse_each()
        self.recv_ns.extend(self._recv)
        self._buf = bytearray()
        self._sizes = array("I")
        self._recv = array("q")

    def _parse_uniform(self) -> bool:
        size = self._sizes[0]
        layout = _wrench_layout(memoryview(self._buf)[:size], self.is2, self.stamped)
        if layout is None or size < layout[1] + _SIX.size:
            return False
        sizes = np.frombuffer(self._sizes, np.uint32)
        if np.any(sizes != size):
            return False
        rows = np.frombuffer(self._buf, np.uint8).reshape(-1, size)
        if self.is2 and not np.all((rows[:, 0] == 0) & ((rows[:, 1] == 1) | (rows[:, 1] == 3))):
            return False  # not all little-endian CDR
        offset = layout[1]
        if self.stamped:
            name_len = np.ascontiguousarray(rows[:, 12:16]).view("<u4")
            if np.any(name_len != name_len[0]):
                return False
            sec = np.ascontiguousarray(rows[:, 4:8]).view("<i4" if self.is2 else "<u4")
            nsec = np.ascontiguousarray(rows[:, 8:12]).view("<u4")
            stamps = sec.astype(np.int64) * NS_PER_S + nsec
            self.stamp_ns.frombytes(stamps.tobytes())
        values = np.ascontiguousarray(rows[:, offset:offset + _SIX.size]).view("<f8")
        self.values.frombytes(values.astype(np.float64, copy=False).tobytes())
        return True

    def _parse_each(self) -> None:
        view = memoryview(self._buf)
        start = 0
        for size in self._sizes:
            raw = view[start:start + size]
            start += size
            parsed = wrench_values(raw, self.is2, self.stamped)
            if parsed is None:  # an unusual layout: let the fallback decode it
                parsed = self.fallback(bytes(raw))
            stamp, values = parsed
            if self.stamped:
                self.stamp_ns.append(stamp if stamp is not None else 0)
            self.values.extend(values)

    def arrays(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64] | None,
                              npt.NDArray[np.float64]]:
        """(receive times ns (n,), header stamps ns (n,) or None for Wrench, values (n, 6)),
        everything added (parsed first); writable arrays over the collected buffers."""
        self.parse()
        recv = np.asarray(memoryview(self.recv_ns), np.int64)
        stamps = np.asarray(memoryview(self.stamp_ns), np.int64) if self.stamped else None
        values = np.asarray(memoryview(self.values), np.float64).reshape(-1, 6)
        return recv, stamps, values

"""Recovery of damaged ROS 1 bags (truncated, or never indexed) by a linear scan.

rosbags reads a ROS 1 bag through its index, which sits at the end of the file and is only
written when the recorder closes the bag. A file cut short ("Bag index looks damaged") or left
behind by a killed recorder (``index_pos = 0``, "Bag is not indexed, reindex before reading.")
therefore cannot be opened at all, although every chunk written before the damage is intact.

:func:`recover_ros1` walks the records of such a file from the start (format v2.0: magic
``#ROSBAG V2.0\\n``, then records of ``uint32 header_len, header, uint32 data_len, data``, the
header being ``uint32 field_len, name=value`` fields), decompresses every complete chunk, and
writes its connections and messages to a fresh, indexed bag with :class:`rosbags.rosbag1.Writer`.
It stops at the first record that is cut off or corrupt; everything from there to the end of
the file is counted as discarded. Memory is bounded by one chunk (compressed plus decompressed)
plus the index the rosbags writer keeps until it closes the bag (~150 bytes a message).

One module of about 550 lines on purpose: the record parser, the chunk decoder, the fast
message-header path and the writer are one linear scan, whose invariants (where it stops,
what counts as discarded, what is copied byte for byte) read best in one place.
"""

from __future__ import annotations

import bz2
import os
import struct
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

# lz4 is a dependency of rosbags, which writes and reads lz4 chunks with lz4.frame; using the
# same module guarantees we accept exactly the chunks rosbags would.
from lz4.frame import decompress as _lz4_decompress
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer
from rosbags.typesys.msg import normalize_msgtype

from contact_viewer.errors import BagError
from contact_viewer.units import NS_PER_S

__all__ = ["RecoveryReport", "format_bytes", "recover_ros1"]

_MAGIC = b"#ROSBAG V2.0\n"

# Record op codes (ROS bag format 2.0).
_OP_MSGDATA = 0x02
_OP_BAGHEADER = 0x03
_OP_IDXDATA = 0x04
_OP_CHUNK = 0x05
_OP_CHUNK_INFO = 0x06
_OP_CONNECTION = 0x07

# A record header holds a handful of short fields, except a connection's, which carries the
# full message definition (tens of kB for deep types). Anything above this is garbage read as a
# length, and must not make us allocate gigabytes.
_MAX_HEADER_BYTES = 16 << 20

_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")  # sec, nsec

# The three fields of a message record's header, as rosbags (op, conn, time) and the ROS C++
# recorder (conn, op, time: a sorted std::map) write them. Unpacking these fixed 38-byte layouts
# with one struct call is ~5x faster than the generic field parser, which matters for bags of
# hundreds of thousands of small messages; anything else takes the generic path.
_OP_FIELD = b"\x04\x00\x00\x00op=\x02"
_CONN_FIELD = b"\x09\x00\x00\x00conn="
_TIME_FIELD = b"\x0d\x00\x00\x00time="
_MSG_HEADER_LEN = len(_OP_FIELD) + len(_CONN_FIELD) + 4 + len(_TIME_FIELD) + 8  # 38 bytes
_OP_CONN = _OP_FIELD + _CONN_FIELD
# Whole record start: header length | op and conn names | conn | time name | sec, nsec | data length
_MSG_RECORD = struct.Struct(f"<I{len(_OP_CONN)}sI{len(_TIME_FIELD)}sIII")
# The same for the C++ order: header length | conn name | conn | op | time name | sec, nsec | length
_MSG_RECORD_CPP = struct.Struct(f"<I{len(_CONN_FIELD)}sI{len(_OP_FIELD)}s{len(_TIME_FIELD)}sIII")
assert _MSG_RECORD.size == _MSG_RECORD_CPP.size == 4 + _MSG_HEADER_LEN + 4


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_ros1` salvaged from a damaged bag.

    Attributes:
        chunks_recovered: Complete chunks copied to the new bag.
        messages_recovered: Messages in those chunks (all copied byte for byte).
        bytes_discarded: Bytes from the first incomplete or corrupt record to the end of the
            file (0 when the whole file was readable, as in an unindexed bag).
        connections: Connections (topic, type, publisher) in the new bag.
        stop_reason: Why the scan stopped before the end of the file ("" when it did not);
            ``"incomplete"`` for a record cut off by the end of the file, otherwise a short
            description of the corruption.
    """

    chunks_recovered: int
    messages_recovered: int
    bytes_discarded: int
    connections: int
    stop_reason: str = ""

    def summary(self) -> str:
        """One line for a warning, e.g. ``recovered 12 complete chunks (3,400 messages); ...``."""
        chunks = f"{self.chunks_recovered:,} complete chunk" + (
            "" if self.chunks_recovered == 1 else "s"
        )
        line = f"recovered {chunks} ({self.messages_recovered:,} messages)"
        if self.bytes_discarded == 0:
            return f"{line}; the index was rebuilt, nothing was lost"
        lost = format_bytes(self.bytes_discarded)
        if self.stop_reason in ("", "incomplete"):
            return f"{line}; {lost} at the end was incomplete and skipped"
        return f"{line}; {lost} at the end was skipped: {self.stop_reason}"


def format_bytes(n: int) -> str:
    """``n`` bytes in decimal units ("512 bytes", "12.3 kB", "1.2 MB", "3.4 GB")."""
    if n < 1000:
        return f"{n} byte" + ("" if n == 1 else "s")
    for power, unit in enumerate(("kB", "MB", "GB"), start=1):
        scale = 1000.0**power
        if n < scale * 1000 or unit == "GB":
            return f"{n / scale:.1f} {unit}"
    raise AssertionError("unreachable")  # pragma: no cover


class _IncompleteError(Exception):
    """The file ends inside a record."""


class _CorruptError(Exception):
    """A record cannot be parsed or decompressed; the message says which and where."""


@dataclass(frozen=True)
class _ConnInfo:
    """A connection record's fields, as stored in the bag."""

    topic: str
    msgtype: str  # ROS 1 spelling, e.g. "audio_common_msgs/AudioData"
    md5sum: str
    msgdef: str
    callerid: str | None
    latching: int | None


def _parse_fields(buf: bytes, start: int, end: int) -> dict[bytes, bytes]:
    """Fields ``name=value`` of the record header in ``buf[start:end]``.

    Raises:
        _CorruptError: A field length runs past the header or a field has no ``=``.
    """
    fields: dict[bytes, bytes] = {}
    pos = start
    while pos < end:
        if pos + 4 > end:
            raise _CorruptError("a record header is malformed")
        (size,) = _U32.unpack_from(buf, pos)
        pos += 4
        stop = pos + size
        eq = buf.find(b"=", pos, stop)
        if stop > end or eq < 0:
            raise _CorruptError("a record header is malformed")
        fields[buf[pos:eq]] = buf[eq + 1 : stop]
        pos = stop
    return fields


def _op(fields: dict[bytes, bytes]) -> int:
    """The record's op code (raises _CorruptError when missing)."""
    op = fields.get(b"op")
    if op is None or len(op) != 1:
        raise _CorruptError("a record has no op code")
    return op[0]


def _u32(fields: dict[bytes, bytes], name: bytes) -> int:
    """A uint32 header field (raises _CorruptError when missing or of the wrong size)."""
    value = fields.get(name)
    if value is None or len(value) != 4:
        raise _CorruptError(f"a record has no valid {name.decode()!r} field")
    return int(_U32.unpack(value)[0])


def _text(fields: dict[bytes, bytes], name: bytes) -> str:
    """A string header field (raises _CorruptError when missing or not UTF-8)."""
    value = fields.get(name)
    if value is None:
        raise _CorruptError(f"a connection has no {name.decode()!r} field")
    try:
        return value.decode()
    except UnicodeDecodeError as err:
        raise _CorruptError(f"a connection's {name.decode()!r} field is not UTF-8") from err


def _parse_connection(
    header: dict[bytes, bytes], buf: bytes, start: int, end: int
) -> tuple[int, _ConnInfo]:
    """Connection id and fields of a connection record whose data is ``buf[start:end]``."""
    conn_id = _u32(header, b"conn")
    data = _parse_fields(buf, start, end)
    callerid = _text(data, b"callerid") if b"callerid" in data else None
    latching: int | None = None
    if raw := data.get(b"latching"):
        try:
            latching = int(raw)
        except ValueError:
            # rosbags would fail on this field too; keep the connection, drop the flag.
            latching = None
    msgtype = _text(data, b"type")
    if "/" not in msgtype:
        # Not "package/Name": garbage, and rosbags' writer would fail an assertion on it.
        raise _CorruptError(f"a connection has the invalid type {msgtype!r}")
    info = _ConnInfo(
        # The connection header's topic is authoritative (the record header repeats it).
        topic=_text(data, b"topic") if b"topic" in data else _text(header, b"topic"),
        msgtype=msgtype,
        md5sum=_text(data, b"md5sum"),
        msgdef=_text(data, b"message_definition"),
        callerid=callerid,
        latching=latching,
    )
    return conn_id, info


_Message = tuple[int, int, memoryview]  # connection id, time (ns), raw serialized bytes


def _parse_chunk(data: bytes) -> tuple[list[tuple[int, _ConnInfo]], list[_Message]]:
    """Connection and message records of a decompressed chunk, in file order.

    The messages are zero-copy views into ``data``.

    Raises:
        _CorruptError: A record is malformed, runs past the chunk, or is neither a connection nor
            a message.
    """
    view = memoryview(data)
    conns: list[tuple[int, _ConnInfo]] = []
    msgs: list[_Message] = []
    pos, end = 0, len(data)
    unpack_u32 = _U32.unpack_from
    unpack_record = _MSG_RECORD.unpack_from
    unpack_cpp = _MSG_RECORD_CPP.unpack_from
    record_size = _MSG_RECORD.size
    while pos < end:
        if pos + 4 > end:
            raise _CorruptError("a record inside a chunk is cut off")
        (hlen,) = unpack_u32(data, pos)
        hstart = pos + 4
        hend = hstart + hlen
        if hend + 4 > end:
            raise _CorruptError("a record inside a chunk is cut off")
        if hlen == _MSG_HEADER_LEN and pos + record_size <= end:
            # Fast path for the two usual message header layouts (see _OP_FIELD).
            _, names, conn_id, time_name, sec, nsec, dlen = unpack_record(data, pos)
            if names != _OP_CONN or time_name != _TIME_FIELD:
                _, conn_name, conn_id, op_field, time_name, sec, nsec, dlen = unpack_cpp(data, pos)
                if conn_name != _CONN_FIELD or op_field != _OP_FIELD or time_name != _TIME_FIELD:
                    dlen = -1
            if dlen >= 0:
                dstart = pos + record_size
                dend = dstart + dlen
                if dend > end:
                    raise _CorruptError("a record inside a chunk is cut off")
                msgs.append((conn_id, sec * NS_PER_S + nsec, view[dstart:dend]))
                pos = dend
                continue
        fields = _parse_fields(data, hstart, hend)
        (dlen,) = unpack_u32(data, hend)
        dstart = hend + 4
        dend = dstart + dlen
        if dend > end:
            raise _CorruptError("a record inside a chunk is cut off")
        op = _op(fields)
        if op == _OP_MSGDATA:
            time = fields.get(b"time")
            if time is None or len(time) != 8:
                raise _CorruptError("a message has no valid time")
            sec, nsec = _TIME.unpack(time)
            msgs.append((_u32(fields, b"conn"), sec * NS_PER_S + nsec, view[dstart:dend]))
        elif op == _OP_CONNECTION:
            conns.append(_parse_connection(fields, data, dstart, dend))
        else:
            raise _CorruptError(f"a chunk holds a record of unexpected op {op:#04x}")
        pos = dend
    return conns, msgs


_DECOMPRESSORS: dict[bytes, Callable[[bytes], bytes]] = {
    b"none": lambda x: x,
    b"lz4": _lz4_decompress,
    b"bz2": bz2.decompress,
}


def _decompress(fields: dict[bytes, bytes], data: bytes, at: int) -> bytes:
    """The decompressed payload of the chunk record at byte ``at`` (raises _CorruptError)."""
    name = fields.get(b"compression", b"")
    size = _u32(fields, b"size")  # uncompressed size, bytes
    label = name.decode(errors="replace")
    try:
        decompress = _DECOMPRESSORS[name]
    except KeyError as err:
        raise _CorruptError(
            f"the chunk at byte {at:,} uses unsupported compression {label!r}"
        ) from err
    try:
        raw = decompress(data)
    # lz4 raises RuntimeError on a corrupt frame, bz2 OSError ("Invalid data stream") or
    # ValueError/EOFError on a cut-off stream.
    except (RuntimeError, OSError, ValueError, EOFError) as err:
        raise _CorruptError(
            f"the {label} chunk at byte {at:,} does not decompress ({err})"
        ) from err
    # A wrong length is the one check that catches corruption lz4 cannot see (no checksums).
    if len(raw) != size:
        raise _CorruptError(
            f"the chunk at byte {at:,} decompresses to {len(raw):,} bytes, not {size:,}"
        )
    return raw


def _read_exact(f: BinaryIO, n: int) -> bytes:
    """Exactly ``n`` bytes from ``f`` (raises _IncompleteError at end of file)."""
    data = f.read(n)
    if len(data) != n:
        raise _IncompleteError
    return data


class _FastWriter(Writer):
    """rosbags' Writer with a cheaper :meth:`write` that produces the same bytes.

    ``Writer.write`` builds a header dict per message and checks the connection against a
    list; at ~5 us a message that is most of the time to recover a bag of 400,000 small
    messages. This override packs the identical record with one struct call and updates the
    in-progress chunk exactly as the original does (rosbags 0.11 internals; a test compares
    the output with the plain Writer's byte for byte).
    """

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one message (time in ns) to the open chunk; flush the chunk when full."""
        self.write_messages([(0, timestamp, data)], {0: connection})

    def write_messages(
        self,
        messages: Iterable[tuple[int, int, bytes | memoryview]],
        targets: Mapping[int, Connection],
    ) -> None:
        """Write ``(input connection id, time in ns, raw bytes)`` messages in order.

        ``targets`` maps each input connection id to a connection of this writer. One call
        for a whole chunk saves a Python call and several attribute lookups per message.
        """
        pack = _MSG_RECORD.pack
        threshold = self.chunk_threshold
        chunk = self.chunks[-1]
        buf, index, start, end = chunk.data, chunk.connections, chunk.start, chunk.end
        for conn_id, timestamp, data in messages:
            out_id = targets[conn_id].id
            index[out_id].append((timestamp, buf.tell()))
            # Comparisons, not min()/max(): a builtin call per message costs ~10 % here.
            if timestamp < start:
                start = timestamp
            if timestamp > end:
                end = timestamp
            sec, nsec = divmod(timestamp, NS_PER_S)
            buf.write(pack(_MSG_HEADER_LEN, _OP_CONN, out_id, _TIME_FIELD, sec, nsec, len(data)))
            buf.write(data)
            if buf.tell() > threshold:
                chunk.start, chunk.end = start, end
                self.write_chunk(chunk)  # appends a fresh chunk
                chunk = self.chunks[-1]
                buf, index, start, end = chunk.data, chunk.connections, chunk.start, chunk.end
        chunk.start, chunk.end = start, end


class _Output:
    """The recovered bag, opened lazily so that a failed recovery leaves no file behind."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.writer: _FastWriter | None = None
        self.by_id: dict[int, Connection] = {}  # input connection id -> output connection
        # Two input connections with identical fields (a publisher that reconnected) must map
        # to one output connection: Writer.add_connection refuses the second.
        self.by_info: dict[_ConnInfo, Connection] = {}

    def open(self, compression: bytes) -> _FastWriter:
        """Open the writer; lz4 output for compressed input, so the copy stays small.

        bz2 input is written as lz4: bz2 compresses at a few MB/s and decompresses at ~12 MB/s,
        which would make both recovery and every later read of the copy slow.
        """
        if self.writer is None:
            writer = _FastWriter(self.path)
            if compression != b"none":
                writer.set_compression(Writer.CompressionFormat.LZ4)
            writer.open()
            self.writer = writer
        return self.writer

    def connection(self, conn_id: int, info: _ConnInfo) -> Connection:
        """The output connection for input connection ``conn_id``, added on first use."""
        out = self.by_id.get(conn_id)
        if out is None:
            out = self.by_info.get(info)
            if out is None:
                assert self.writer is not None
                # msgdef + md5sum given explicitly: the writer then stores them verbatim
                # instead of regenerating them from a typestore, so custom types survive.
                out = self.writer.add_connection(
                    info.topic,
                    normalize_msgtype(info.msgtype),
                    msgdef=info.msgdef,
                    md5sum=info.md5sum,
                    callerid=info.callerid,
                    latching=info.latching,
                )
                self.by_info[info] = out
            self.by_id[conn_id] = out
        return out


def recover_ros1(path: Path, out_path: Path) -> RecoveryReport:
    """Copy every complete chunk of the damaged ROS 1 bag ``path`` into a new bag ``out_path``.

    The file is read linearly, one record at a time, so memory stays bounded by one chunk
    (plus the writer's index, ~150 bytes a message).
    Messages keep their raw bytes, connection and time (ns), in file order; connections keep
    their topic, type, md5sum, message definition, callerid and latching flag. The new bag is
    indexed, so :class:`rosbags.highlevel.AnyReader` opens it. The scan stops at the first
    record that is cut off by the end of the file or cannot be parsed or decompressed.

    Args:
        path: The damaged bag (truncated, or never indexed).
        out_path: Where to write the recovered bag; must not exist, and must end in ``.bag``
            for AnyReader to read it as ROS 1.

    Returns:
        What was recovered and how many bytes at the end were discarded.

    Raises:
        BagError: ``path`` cannot be read, is not a ROS 1 v2.0 bag, is encrypted, or holds no
            complete chunk. Nothing is written to ``out_path`` then.
        FileExistsError: ``out_path`` exists (the rosbags writer never overwrites).
    """
    path, out_path = Path(path), Path(out_path)
    if out_path.exists():
        raise FileExistsError(f"{out_path} exists already, not overwriting")
    try:
        f = path.open("rb")
    except OSError as err:
        raise BagError(f"cannot be read for recovery: {err.strerror}", path=path) from err
    out = _Output(out_path)
    try:
        with f:
            report = _scan(f, path, out)
        if out.writer is not None:
            out.writer.close()
    except BaseException:
        # Never leave a half-written bag behind: the caller would open it as if it were good.
        if out.writer is not None:
            out.writer.abort()
            out_path.unlink(missing_ok=True)
        raise
    return report


def _scan(f: BinaryIO, path: Path, out: _Output) -> RecoveryReport:
    """Walk the records of ``f`` and copy complete chunks to ``out`` (see recover_ros1)."""
    size = os.fstat(f.fileno()).st_size  # bytes
    if f.read(len(_MAGIC)) != _MAGIC:
        raise BagError("not a ROS 1 (v2.0) bag: the file magic is invalid", path=path)

    infos: dict[int, _ConnInfo] = {}  # every connection seen so far, by input id
    chunks = messages = 0
    pos = len(_MAGIC)  # start of the current record, bytes
    stop_reason = ""
    first = True
    while pos < size:
        try:
            (hlen,) = _U32.unpack(_read_exact(f, 4))
            if hlen > _MAX_HEADER_BYTES:
                raise _CorruptError(f"the record at byte {pos:,} has an implausible header length")
            header = _read_exact(f, hlen)
            fields = _parse_fields(header, 0, hlen)
            (dlen,) = _U32.unpack(_read_exact(f, 4))
            data_pos = pos + 8 + hlen
            if data_pos + dlen > size:
                raise _IncompleteError
            op = _op(fields)

            if first:
                # The bag header comes first; without it the file is not a bag we understand.
                if op != _OP_BAGHEADER:
                    raise BagError(
                        "not a ROS 1 bag: it does not start with a bag header", path=path
                    )
                if fields.get(b"encryptor"):
                    raise BagError("encrypted bags cannot be recovered", path=path)
                first = False

            if op == _OP_CHUNK:
                raw = _decompress(fields, _read_exact(f, dlen), pos)
                try:
                    conns, msgs = _parse_chunk(raw)
                except _CorruptError as err:
                    raise _CorruptError(f"the chunk at byte {pos:,} is corrupt: {err}") from err
                new = dict(conns)
                known = infos | new
                # Check the whole chunk before writing any of it: a chunk is copied entirely
                # or not at all.
                if any(conn_id not in known for conn_id, _, _ in msgs):
                    raise _CorruptError(
                        f"the chunk at byte {pos:,} has messages of unknown connections"
                    )
                writer = out.open(fields.get(b"compression", b"none"))
                for conn_id, info in new.items():
                    # The first definition of an id wins; a recorder never redefines one.
                    infos.setdefault(conn_id, info)
                for conn_id in {m[0] for m in msgs}:
                    out.connection(conn_id, infos[conn_id])
                writer.write_messages(msgs, out.by_id)
                chunks += 1
                messages += len(msgs)
            elif op == _OP_CONNECTION:
                # Outside chunks, connections are repeated in the index at the end of the file.
                conn_id, info = _parse_connection(fields, _read_exact(f, dlen), 0, dlen)
                infos.setdefault(conn_id, info)
            elif op in (_OP_BAGHEADER, _OP_IDXDATA, _OP_CHUNK_INFO):
                # Padding and index records: the writer builds a fresh index.
                f.seek(dlen, os.SEEK_CUR)
            else:
                raise _CorruptError(f"the record at byte {pos:,} has unknown op {op:#04x}")
        except _IncompleteError:
            stop_reason = "incomplete"
            break
        except _CorruptError as err:
            stop_reason = str(err)
            break
        pos = data_pos + dlen

    discarded = max(0, size - pos) if stop_reason else 0
    if chunks == 0:
        why = (
            f"the file ends inside the record at byte {pos:,}"
            if stop_reason == "incomplete"
            else stop_reason
        )
        raise BagError(
            "no complete chunk could be recovered" + (f" ({why})" if why else ""), path=path
        )
    return RecoveryReport(
        chunks_recovered=chunks,
        messages_recovered=messages,
        bytes_discarded=discarded,
        connections=len(out.by_info),
        stop_reason=stop_reason,
    )

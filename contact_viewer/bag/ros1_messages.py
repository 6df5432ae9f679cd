"""A ROS 1 bag's messages read a chunk at a time with numpy, from its index in arrays
(:mod:`contact_viewer.bag.compact_index`), instead of rosbags' Python parse of each record.

rosbags' ``Reader.messages`` parses every message record's header in Python (about 4 µs a
message): 4.4 s of the 900,000 force messages of an hour at 250 Hz, more than reading its
108,000 camera frames. Here each chunk is read once (rosbags' own chunk records and
decompressors) and the records of its messages located with numpy: the header of each is
checked against the first's (same fields and length, op 2: message data, the index's
connection and time), the data taken from after it. A chunk whose records do not all look
like that is read record by record as rosbags reads them (a connection record before a
message skipped, rosbags' errors raised).

:func:`messages` yields (connection, time ns, bytes) in rosbags' order (by time; equal times
in the order of ``connections``, then of the index). The messages of the connections named
in ``columns`` are not yielded but handed, a chunk at a time, to their sink as a
:class:`MessageColumn` (where each one's bytes are, its time); a sink is given each chunk
once, in the order chunks are first needed (times across calls are not in order when chunks
overlap in time).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from io import BytesIO
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.bag.compact_index import CompactIndex, header_fields
from contact_viewer.units import NS_PER_S

_MSGDATA = 2  # rosbags' RecordType.MSGDATA


@dataclass(frozen=True)
class MessageColumn:
    """One chunk's messages of one connection, in index order (or what a reader made of
    them: ``streams.types.EncodedFrames`` holds the pictures in a chunk of camera messages).

    Attributes:
        buffer: the bytes that hold them; valid only during the sink's call (the chunk's
            buffer is read into again for the next chunk), so a sink copies what it keeps.
        spans: shape (n, 2), int64: where message ``i``'s data is, ``buffer[start:end]``.
        times: shape (n,), int64: each one's time, ns (as the sink is given them: the
            receive time).
    """

    buffer: bytes | memoryview
    spans: npt.NDArray[np.int64]
    times: npt.NDArray[np.int64]

    @property
    def sizes(self) -> npt.NDArray[np.int64]:
        """Each message's size, bytes."""
        return self.spans[:, 1] - self.spans[:, 0]

    def joined(self) -> bytes:
        """The messages' data one after the other (a copy)."""
        sizes = self.sizes
        if sizes.size and np.all(sizes == sizes[0]):  # a recorder's: one gather
            buf = np.frombuffer(self.buffer, np.uint8)
            rows: npt.NDArray[np.uint8] = buf[self.spans[:, :1] + np.arange(int(sizes[0]))]
            return rows.tobytes()
        return b"".join(self.buffer[s:e] for s, e in self.spans.tolist())

    def messages(self) -> Iterator[tuple[int, bytes]]:
        """(time ns, data) of each message, its data copied."""
        for (start, end), t_ns in zip(self.spans.tolist(), self.times.tolist(), strict=True):
            yield t_ns, bytes(self.buffer[start:end])

    def select(self, keep: npt.NDArray[np.bool_]) -> MessageColumn:
        """The messages where ``keep`` (shape (n,)) is True, in the same buffer."""
        return MessageColumn(self.buffer, self.spans[keep], self.times[keep])

    def __len__(self) -> int:
        return int(self.times.size)


#: Receives one chunk's messages of a connection (the connection, the messages).
ColumnSink = Callable[[Any, MessageColumn], None]


def can_read(reader: Any) -> bool:
    """Whether :func:`messages` reads this rosbags reader: a ROS 1 ``Reader`` whose index is
    in arrays."""
    indexes = getattr(reader, "indexes", None)
    return (isinstance(indexes, dict) and bool(indexes)
            and all(isinstance(v, CompactIndex) for v in indexes.values())
            and isinstance(getattr(reader, "chunks", None), dict))


def messages(reader: Any, connections: Sequence[Any],
             columns: Mapping[int, ColumnSink] | None = None
             ) -> Iterator[tuple[Any, int, bytes]]:
    """The messages of ``connections`` of an open rosbags ROS 1 ``Reader`` (:func:`can_read`)
    as ``reader.messages(connections)`` yields them, but those of the connection ids in
    ``columns``, which go to their sinks (see the module). Raises rosbags' ``ReaderError``
    on a damaged chunk, after the messages before it."""
    columns = columns or {}
    by_id = {c.id: c for c in reader.connections}
    rows = [c for c in connections if c.id not in columns]
    times, chunk_pos, offsets, conn_ids = _merged(reader, rows)
    order = np.argsort(times, kind="stable")  # rosbags' heapq.merge of the sorted lists
    times, chunk_pos, offsets, conn_ids = (times[order], chunk_pos[order], offsets[order],
                                           conn_ids[order])
    # Per chunk, the column messages it holds (handed on when the chunk is first read).
    pending: dict[int, list[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]]] = {}
    for conn_id in columns:
        if conn_id not in reader.indexes:
            continue
        c_times, c_pos, c_offsets = reader.indexes[conn_id].columns
        for lo, hi in _runs(c_pos):
            pending.setdefault(int(c_pos[lo]), []).append(
                (conn_id, c_times[lo:hi], c_offsets[lo:hi]))

    read_chunk = _ChunkReader(reader)

    def chunk(pos: int) -> bytes | memoryview:
        raw = read_chunk(pos)
        for conn_id, c_times, c_offsets in pending.pop(pos, ()):
            columns[conn_id](by_id[conn_id], _column(raw, c_offsets, c_times, conn_id))
        return raw

    for lo, hi in _runs(chunk_pos):
        raw = chunk(int(chunk_pos[lo]))
        spans = _spans(raw, offsets[lo:hi], times[lo:hi], conn_ids[lo:hi])
        if spans is None:  # a record not as the others: rosbags' own reading
            for i in range(lo, hi):
                conn_id, data = _record(raw, int(offsets[i]), int(times[i]))
                yield by_id[conn_id], int(times[i]), data
            continue
        for i, (start, end) in zip(range(lo, hi), spans.tolist(), strict=True):
            yield by_id[int(conn_ids[i])], int(times[i]), bytes(raw[start:end])
    for pos in sorted(pending, key=lambda p: int(reader.chunks[p].datapos)):
        chunk(pos)  # chunks of column messages only


def _runs(values: npt.NDArray[np.int64]) -> list[tuple[int, int]]:
    """(start, end) of each run of equal consecutive ``values`` (entries of one chunk)."""
    starts = np.flatnonzero(np.r_[True, values[1:] != values[:-1]]) if values.size else ()
    return list(itertools.pairwise([*map(int, starts), int(values.size)]))


def _merged(reader: Any, rows: Sequence[Any]) -> tuple[npt.NDArray[np.int64], ...]:
    """The index entries of ``rows``' connections one after the other: times, chunk
    positions, offsets and connection ids."""
    parts = [reader.indexes[c.id].columns for c in rows if c.id in reader.indexes]
    if not parts:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty, empty
    ids = [np.full(p[0].size, c.id, np.int64) for c, p in zip(
        [c for c in rows if c.id in reader.indexes], parts, strict=True)]
    return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]), np.concatenate(ids))


class _ChunkReader:
    """A chunk's records, decompressed (rosbags' chunk records, reading and decompressors).

    An uncompressed chunk is read into one buffer kept for the next (a view of it is
    returned, valid until the next call), not into new bytes each time: a 1 MB allocation a
    chunk, freed a chunk later, left about 100 MiB of the heap in use between two returns of
    freed memory on the 60-min bag."""

    def __init__(self, reader: Any) -> None:
        from rosbags.rosbag1.reader import decompressors

        self.reader = reader
        self._plain = decompressors["none"]
        self._buffer = bytearray()

    def __call__(self, pos: int) -> bytes | memoryview:
        from rosbags.rosbag1.reader import ReaderError, read_bytes

        record, bio = self.reader.chunks[pos], self.reader.bio
        bio.seek(record.datapos)
        if record.decompressor is not self._plain:
            return bytes(record.decompressor(read_bytes(bio, record.datasize)))
        if len(self._buffer) < record.datasize:
            self._buffer = bytearray(record.datasize)
        view = memoryview(self._buffer)[:record.datasize]
        got = bio.readinto(view)
        if got != record.datasize:  # rosbags' read_bytes' own error
            raise ReaderError(f"Got only {got} of requested {record.datasize} bytes.")
        return view


def _spans(raw: bytes | memoryview, offsets: npt.NDArray[np.int64], times: npt.NDArray[np.int64],
           conn_ids: npt.NDArray[np.int64]) -> npt.NDArray[np.int64] | None:
    """(start, end) of each message's data in the chunk ``raw``, or None unless every
    record at ``offsets`` is a message data record whose header has the first one's fields
    and length, its entry's connection and time (see the module)."""
    first = int(offsets[0])
    if first < 0 or first + 4 > len(raw):
        return None
    head_len = int.from_bytes(raw[first:first + 4], "little")
    layout = _layout(bytes(raw[first + 4:first + 4 + head_len]))
    width = 8 + head_len  # header length, header, data length
    if layout is None or int(offsets.min()) < 0 or int(offsets.max()) + width > len(raw):
        return None
    conn_at, time_at = layout
    buf = np.frombuffer(raw, np.uint8)
    n = offsets.size
    heads = buf[offsets[:, None] + np.arange(width)]
    # What every header must be: the first one's, with its entry's connection and time.
    expected = np.empty_like(heads)
    expected[:] = heads[0]
    expected[:, conn_at:conn_at + 4] = conn_ids.astype("<u4").view(np.uint8).reshape(n, 4)
    stamp = np.stack([times // NS_PER_S, times % NS_PER_S], axis=1).astype("<u4")
    expected[:, time_at:time_at + 8] = stamp.view(np.uint8).reshape(n, 8)
    expected[:, -4:] = heads[:, -4:]  # the data's length: each its own
    if not np.array_equal(heads, expected):
        return None
    starts = offsets + width
    ends = starts + np.ascontiguousarray(heads[:, -4:]).view("<u4")[:, 0]
    if int(ends.max()) > len(raw):
        return None
    return np.stack([starts, ends], axis=1)


def _layout(header: bytes) -> tuple[int, int] | None:
    """Where a message data record's connection id and time are (offsets from the record's
    start), from its header's fields; None unless it is one (op 2, both fields there)."""
    fields = header_fields(header)
    if fields is None:
        return None
    op, conn, time = (fields.get(name, (0, b"")) for name in (b"op", b"conn", b"time"))
    if op[1] != bytes([_MSGDATA]) or len(conn[1]) != 4 or len(time[1]) != 8:
        return None
    return 4 + conn[0], 4 + time[0]  # after the record's length field too


def _record(raw: bytes | memoryview, offset: int, time: int) -> tuple[int, bytes]:
    """(connection id, data) of the message record at ``offset``, read as rosbags'
    ``Reader.messages`` reads it (a connection record before it skipped; its errors)."""
    from rosbags.rosbag1.reader import Header, ReaderError, RecordType, read_bytes, read_uint32

    chunk = BytesIO(raw)
    chunk.seek(offset)
    while True:
        header = Header.read(chunk)
        have = header.get_uint8("op")
        if have != RecordType.CONNECTION:
            break
        chunk.seek(read_uint32(chunk), os.SEEK_CUR)
    if have != RecordType.MSGDATA:
        raise ReaderError("Expected to find message data.")
    data = read_bytes(chunk, read_uint32(chunk))
    if header.get_time("time") != time:
        raise ReaderError("a message's time is not its index entry's.")
    return header.get_uint32("conn"), data


def _column(raw: bytes | memoryview, offsets: npt.NDArray[np.int64], times: npt.NDArray[np.int64],
            conn_id: int) -> MessageColumn:
    """One connection's messages in the chunk ``raw`` (in index order)."""
    spans = _spans(raw, offsets, times, np.full(offsets.size, conn_id, np.int64))
    if spans is not None:
        return MessageColumn(raw, spans, times)
    datas = [_record(raw, int(o), int(t))[1] for o, t in zip(offsets, times, strict=True)]
    sizes = np.array([len(d) for d in datas], np.int64)
    ends = np.cumsum(sizes)
    return MessageColumn(b"".join(datas), np.stack([ends - sizes, ends], axis=1), times)

"""rosbags' ROS 1 message index kept in int64 arrays: 24 bytes a message instead of ~170,
and read with numpy instead of a Python loop over its entries.

For as long as a ROS 1 bag is open, rosbags' reader keeps one ``IndexData`` tuple (time,
chunk position, offset: three Python ints) per message: about 184 MB for the 1.09 million
messages of an hour at 250 Hz of force, 30 fps and 22.05 kHz audio, the largest part of a
long view's memory after the audio itself. Making them is most of opening such a bag too:
rosbags parses each 12-byte entry in Python (2.4 s of the hour's 2.5 s to open).

:func:`read_index_as_arrays`, called on a reader before it opens, has it parse each index
record with numpy into arrays instead (the record's header is checked as rosbags checks it;
a record that does not look as expected is read by rosbags itself), and :func:`compact_index`,
after it opens, puts each connection's entries in a :class:`CompactIndex` in rosbags' own
order (by time, equal times in the order read) and the message counts back on the
connections. The reader then merges them as before (``Reader.messages``: ``heapq.merge`` of
``reader.indexes[id]``): a :class:`CompactIndex` yields the same tuples when iterated, and
:mod:`contact_viewer.bag.ros1_messages` reads its arrays directly.

A reader opened without :func:`read_index_as_arrays` has its lists of tuples compacted
instead. Freeing the tuples alone gives no memory back: the reader made its chunk records
(one a chunk, kept while the bag is open) between each chunk's index entries, so every block
of memory that held entries also holds a few records and stays. The records are therefore
made again (equal values, new objects) once the entries are gone (on the hour-long bag: the
open reader's process went from 216 MiB to 77 MiB).

Only what is described is touched; a reader whose state does not look like it is left as
it is (its index then kept as rosbags holds it).
"""

from __future__ import annotations

import struct
from collections import defaultdict
from collections.abc import Iterator
from itertools import repeat
from types import MethodType
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.units import NS_PER_S

#: A reader's lists of tuples are compacted from this many messages on (below, they take
#: under 17 MB, and the tuples made again while iterating would cost more time than that is
#: worth). An index read as arrays is always kept as arrays.
COMPACT_FROM_MESSAGES = 100_000
#: Entries turned back into tuples at a time while iterating.
_BLOCK = 4096
_INDEX_FIELDS = ("time", "chunk_pos", "offset")
_CHUNK_FIELDS = ("datasize", "datapos", "decompressor")
#: An index data record's entry: time (seconds, nanoseconds) and offset in its chunk.
_ENTRY = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])
#: Its header: 4 bytes of length, 47 of fields (op, ver, conn, count), 4 of data length.
_HEAD_BYTES = 55
_INDEX_OP = 4  # rosbags' RecordType.IDXDATA
_ARRAYS = "_contact_viewer_index_arrays"  # where a reader keeps what it read as arrays


class CompactIndex:
    """One connection's index entries, in their order, as three int64 arrays (time ns,
    chunk position, offset in the chunk: :attr:`columns`).

    Iterating yields ``entry_type`` tuples (rosbags' ``IndexData``) of those values.
    """

    def __init__(self, times: npt.NDArray[np.int64], chunk_pos: npt.NDArray[np.int64],
                 offsets: npt.NDArray[np.int64], entry_type: type) -> None:
        self.columns = (times, chunk_pos, offsets)
        self._type = entry_type

    @classmethod
    def from_entries(cls, entries: list[Any], entry_type: type) -> CompactIndex:
        """The index of these tuples (time, chunk position, offset), in their order."""
        n = len(entries)
        times, chunk_pos, offsets = (np.fromiter((entry[k] for entry in entries), np.int64, n)
                                     for k in range(3))
        return cls(times, chunk_pos, offsets, entry_type)

    def __len__(self) -> int:
        return int(self.columns[0].size)

    @property
    def nbytes(self) -> int:
        """Bytes of its arrays."""
        return sum(int(column.nbytes) for column in self.columns)

    def __iter__(self) -> Iterator[Any]:
        make = tuple.__new__  # the named tuple without its Python-level __new__
        times, chunks, offsets = self.columns
        for lo in range(0, times.size, _BLOCK):
            hi = lo + _BLOCK
            rows = zip(times[lo:hi].tolist(), chunks[lo:hi].tolist(),
                       offsets[lo:hi].tolist(), strict=True)
            yield from map(make, repeat(self._type), rows)


def read_index_as_arrays(reader: Any) -> bool:
    """Have a rosbags ROS 1 ``Reader`` that is not open yet read its index records into
    arrays (see the module); :func:`compact_index` finishes the job once it is open. False
    (nothing done) for another kind of reader."""
    from rosbags.rosbag1 import Reader

    if not isinstance(reader, Reader) or getattr(reader, "bio", None) is not None:
        return False
    setattr(reader, _ARRAYS, defaultdict(list))
    reader.read_index_data = MethodType(_read_index_data, reader)  # type: ignore[method-assign]
    return True


def _read_index_data(reader: Any, pos: int, indexes: dict[int, list[Any]]) -> None:
    """``Reader.read_index_data`` with numpy: one index record at the file's position, its
    entries kept as an array under the reader's :data:`_ARRAYS`; a record that does not look
    as rosbags expects is read by rosbags (its errors included), its entries moved over."""
    arrays: dict[int, list[tuple[int, npt.NDArray[np.void]]]] = getattr(reader, _ARRAYS)
    start = reader.bio.tell()
    head = reader.bio.read(_HEAD_BYTES)
    fields = _index_header(head)
    if fields is not None:
        conn, count = fields
        data = reader.bio.read(count * _ENTRY.itemsize)
        if len(data) == count * _ENTRY.itemsize:
            arrays[conn].append((pos, np.frombuffer(data, _ENTRY)))
            return
    reader.bio.seek(start)
    read: dict[int, list[Any]] = defaultdict(list)
    type(reader).read_index_data(reader, pos, read)
    for conn, entries in read.items():
        arrays[conn].append((pos, np.array([(t // NS_PER_S, t % NS_PER_S, offset)
                                            for t, _, offset in entries], _ENTRY)))


def header_fields(header: bytes) -> dict[bytes, tuple[int, bytes]] | None:
    """A ROS 1 record header's fields (``len name=value`` each): name -> (offset of the value
    in ``header``, value), or None unless the fields fill it exactly."""
    fields: dict[bytes, tuple[int, bytes]] = {}
    at = 0
    while at + 4 <= len(header):
        (size,) = struct.unpack_from("<I", header, at)
        name, sep, value = header[at + 4:at + 4 + size].partition(b"=")
        if not sep or at + 4 + size > len(header):
            return None
        fields[name] = (at + 4 + len(name) + 1, value)
        at += 4 + size
    return fields if at == len(header) else None


def _index_header(head: bytes) -> tuple[int, int] | None:
    """(connection id, entry count) of an index data record's first bytes, or None unless it
    is one as rosbags reads it (47 bytes of op 4, version 1, conn and count fields)."""
    if len(head) != _HEAD_BYTES or struct.unpack_from("<I", head, 0)[0] != 47:
        return None
    fields = header_fields(head[4:51])
    if fields is None:
        return None
    try:
        op, ver = fields[b"op"][1], fields[b"ver"][1]
        (conn,), (count,) = (struct.unpack("<I", fields[b"conn"][1]),
                             struct.unpack("<I", fields[b"count"][1]))
    except (KeyError, struct.error):
        return None
    if (op != bytes([_INDEX_OP]) or struct.unpack("<I", ver)[0] != 1
            or struct.unpack_from("<I", head, 51)[0] != count * _ENTRY.itemsize):
        return None
    return conn, count


def compact_index(reader: Any, *, from_messages: int | None = None) -> int:
    """Compact the index of an open rosbags ROS 1 ``Reader`` (see the module); returns the
    entries compacted, 0 when the reader was left as it is (another kind of reader, fewer
    than ``from_messages`` messages (default :data:`COMPACT_FROM_MESSAGES`) in lists of
    tuples, or state not as described)."""
    arrays = getattr(reader, _ARRAYS, None)
    if arrays is not None:
        delattr(reader, _ARRAYS)
        return _from_arrays(reader, arrays)
    if from_messages is None:
        from_messages = COMPACT_FROM_MESSAGES
    indexes = getattr(reader, "indexes", None)
    chunks = getattr(reader, "chunks", None)
    if not isinstance(indexes, dict) or not isinstance(chunks, dict) or not chunks:
        return 0
    lists = list(indexes.values())
    if not all(isinstance(entries, list) for entries in lists):
        return 0
    total = sum(len(entries) for entries in lists)
    first = next((entries[0] for entries in lists if entries), None)
    record = next(iter(chunks.values()))
    if (total < from_messages or not _is_named(first, _INDEX_FIELDS)
            or not _is_named(record, _CHUNK_FIELDS)):
        return 0
    entry_type = type(first)
    del lists, first
    for key in list(indexes):
        indexes[key] = CompactIndex.from_entries(indexes[key], entry_type)
    # New objects for the chunk records (see the module): ``+ 0`` makes a new int.
    record_type = type(record)
    del record
    reader.chunks = {pos + 0: record_type(size + 0, start + 0, decompress)
                     for pos, (size, start, decompress) in chunks.items()}
    return total


def _from_arrays(reader: Any, arrays: dict[int, list[tuple[int, npt.NDArray[np.void]]]]
                 ) -> int:
    """The index read as arrays, each connection's entries in rosbags' order (sorted by
    time, stable), and its message counts on the reader's connections."""
    from rosbags.interfaces import Connection
    from rosbags.rosbag1.reader import IndexData

    if not getattr(reader, "connections", None):
        return 0  # a bag of no chunks: rosbags returned before reading an index
    total = 0
    for conn in [c.id for c in reader.connections]:
        parts = arrays.get(conn, [])
        entries = (np.concatenate([part for _, part in parts]) if parts
                   else np.zeros(0, _ENTRY))
        chunk_pos = np.repeat(np.array([pos for pos, _ in parts], np.int64),
                              [part.size for _, part in parts])
        times = entries["sec"].astype(np.int64) * NS_PER_S + entries["nsec"]
        order = np.argsort(times, kind="stable")
        reader.indexes[conn] = CompactIndex(times[order], chunk_pos[order],
                                            entries["offset"].astype(np.int64)[order],
                                            IndexData)
        total += int(times.size)
    reader.connections = [Connection(*c[0:5], len(reader.indexes[c.id]), *c[6:])  # type: ignore[call-arg]
                          for c in reader.connections]
    return total


def _is_named(value: object, fields: tuple[str, ...]) -> bool:
    return isinstance(value, tuple) and getattr(type(value), "_fields", None) == fields

"""rosbags' ROS 1 message index kept in int64 arrays: 24 bytes a message instead of ~170.

For as long as a ROS 1 bag is open, rosbags' reader keeps one ``IndexData`` tuple (time,
chunk position, offset: three Python ints) per message: about 184 MB for the 1.09 million
messages of an hour at 250 Hz of force, 30 fps and 22.05 kHz audio, the largest part of a
long view's memory after the audio itself. After opening, the reader uses its index only to
merge each connection's entries in time order (``Reader.messages``: ``heapq.merge`` of
``reader.indexes[id]``), so :func:`compact_index` puts each connection's entries in a
:class:`CompactIndex`, which yields the same tuples when iterated.

Freeing the tuples alone gives no memory back: the reader made its chunk records (one a
chunk, kept while the bag is open) between each chunk's index entries, so every block of
memory that held entries also holds a few records and stays. The records are therefore made
again (equal values, new objects) once the entries are gone. On the hour-long bag the
open reader's process went from 216 MiB to 77 MiB, and iterating all its messages took 4.7 s
instead of 4.3 s (one run each).

Only what is described is touched; a reader whose state does not look like it is left as
it is (its index then kept as rosbags holds it).
"""

from __future__ import annotations

from collections.abc import Iterator
from itertools import repeat
from typing import Any

import numpy as np
import numpy.typing as npt

#: A bag's index is compacted from this many messages on (below, rosbags' lists take under
#: 17 MB, and the tuples made again while iterating would cost more time than that is worth).
COMPACT_FROM_MESSAGES = 100_000
#: Entries turned back into tuples at a time while iterating.
_BLOCK = 4096
_INDEX_FIELDS = ("time", "chunk_pos", "offset")
_CHUNK_FIELDS = ("datasize", "datapos", "decompressor")


class CompactIndex:
    """One connection's index entries, in their order, as three int64 arrays.

    Iterating yields ``entry_type`` tuples (rosbags' ``IndexData``: time ns, chunk
    position, offset in the chunk), equal to the entries it was made from.
    """

    def __init__(self, entries: list[Any], entry_type: type) -> None:
        n = len(entries)
        self._columns: tuple[npt.NDArray[np.int64], ...] = tuple(
            np.fromiter((entry[k] for entry in entries), np.int64, n) for k in range(3))
        self._type = entry_type

    def __len__(self) -> int:
        return int(self._columns[0].size)

    @property
    def nbytes(self) -> int:
        """Bytes of its arrays."""
        return sum(int(column.nbytes) for column in self._columns)

    def __iter__(self) -> Iterator[Any]:
        make = tuple.__new__  # the named tuple without its Python-level __new__
        times, chunks, offsets = self._columns
        for lo in range(0, times.size, _BLOCK):
            hi = lo + _BLOCK
            rows = zip(times[lo:hi].tolist(), chunks[lo:hi].tolist(),
                       offsets[lo:hi].tolist(), strict=True)
            yield from map(make, repeat(self._type), rows)


def compact_index(reader: Any, *, from_messages: int | None = None) -> int:
    """Compact the index of an open rosbags ROS 1 ``Reader`` (see the module); returns the
    entries compacted, 0 when the reader was left as it is (another kind of reader, fewer
    than ``from_messages`` messages (default :data:`COMPACT_FROM_MESSAGES`), or state not
    as described)."""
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
        indexes[key] = CompactIndex(indexes[key], entry_type)
    # New objects for the chunk records (see the module): ``+ 0`` makes a new int.
    record_type = type(record)
    del record
    reader.chunks = {pos + 0: record_type(size + 0, start + 0, decompress)
                     for pos, (size, start, decompress) in chunks.items()}
    return total


def _is_named(value: object, fields: tuple[str, ...]) -> bool:
    return isinstance(value, tuple) and getattr(type(value), "_fields", None) == fields

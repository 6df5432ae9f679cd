"""A ROS 1 bag's messages a chunk at a time (``bag.ros1_messages``) against rosbags' own
``Reader.messages`` on the same bag: the same messages in the same order, compressed or
not, chunks overlapping in time, equal times; column sinks given exactly the rest; a damaged
record raising rosbags' error after the same messages."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Reader, ReaderError, Writer
from rosbags.typesys import Stores, get_typestore

from contact_viewer.bag import compact_index, ros1_messages

T0 = 1_700_000_000_000_000_000


def _write(path: Path, compression: Writer.CompressionFormat | None = None, *,
           backwards: bool = False, n: int = 300) -> Path:
    """Three topics in ~25 small chunks: /text (strings of varying length), /fixed (same
    size each), /tied (at /text's times: equal times across connections). ``backwards``: the
    second half recorded with times before the first half's (chunks overlap in time)."""
    store = get_typestore(Stores.ROS1_NOETIC)
    writer = Writer(path)
    if compression is not None:
        writer.set_compression(compression)
    writer.chunk_threshold = 1024
    with writer:
        text = writer.add_connection("/text", "std_msgs/msg/String", typestore=store)
        fixed = writer.add_connection("/fixed", "std_msgs/msg/Float64", typestore=store)
        tied = writer.add_connection("/tied", "std_msgs/msg/UInt32", typestore=store)
        for i in range(n):
            t = T0 + i * 4_000_000
            if backwards and i >= n // 2:
                t -= (n // 2) * 4_000_000 + 1_000_000
            if i % 3 == 0:
                writer.write(text, t, store.serialize_ros1(
                    store.types["std_msgs/msg/String"](data="x" * (i % 17)), "std_msgs/msg/String"))
                writer.write(tied, t, store.serialize_ros1(
                    store.types["std_msgs/msg/UInt32"](data=i), "std_msgs/msg/UInt32"))
            writer.write(fixed, t + 1, store.serialize_ros1(
                store.types["std_msgs/msg/Float64"](data=i / 7), "std_msgs/msg/Float64"))
    return path


@contextlib.contextmanager
def _arrays(path: Path) -> Iterator[Any]:
    reader = Reader(path)
    assert compact_index.read_index_as_arrays(reader)
    with reader:
        compact_index.compact_index(reader)
        assert ros1_messages.can_read(reader)
        yield reader


def _rosbags(path: Path, topics: list[str]) -> list[tuple[str, int, bytes]]:
    with Reader(path) as plain:
        conns = [next(c for c in plain.connections if c.topic == t) for t in topics]
        return [(c.topic, t, bytes(raw)) for c, t, raw in plain.messages(connections=conns)]


def _ours(reader: Any, topics: list[str], columns: dict[int, Any] | None = None
          ) -> list[tuple[str, int, bytes]]:
    conns = [next(c for c in reader.connections if c.topic == t) for t in topics]
    return [(c.topic, t, raw) for c, t, raw in ros1_messages.messages(reader, conns, columns)]


CASES = [(None, False), (Writer.CompressionFormat.LZ4, False),
         (Writer.CompressionFormat.BZ2, False), (None, True), (Writer.CompressionFormat.LZ4, True)]


@pytest.mark.parametrize(("compression", "backwards"), CASES,
                         ids=["plain", "lz4", "bz2", "backwards", "lz4-backwards"])
def test_the_same_messages_in_the_same_order_as_rosbags(
        tmp_path: Path, compression: Writer.CompressionFormat | None, backwards: bool) -> None:
    path = _write(tmp_path / "three.bag", compression, backwards=backwards)
    with _arrays(path) as reader:
        assert len(reader.chunks) >= 10
        for topics in (["/text", "/fixed", "/tied"], ["/tied", "/text"], ["/fixed"]):
            expected = _rosbags(path, topics)
            assert _ours(reader, topics) == expected and expected
        ties = _rosbags(path, ["/tied", "/text"])
        assert ties[0][1] == ties[1][1] and ties[0][0] == "/tied"  # connection order on ties


@pytest.mark.parametrize(("compression", "backwards"), CASES[:2] + CASES[3:4],
                         ids=["plain", "lz4", "backwards"])
def test_a_column_sink_is_given_exactly_its_messages_once(
        tmp_path: Path, compression: Writer.CompressionFormat | None, backwards: bool) -> None:
    path = _write(tmp_path / "three.bag", compression, backwards=backwards)
    with _arrays(path) as reader:
        for column in ("/fixed", "/text"):  # sizes all the same, and not
            conn = next(c for c in reader.connections if c.topic == column)
            calls: list[tuple[bytes, np.ndarray, np.ndarray]] = []

            def sink(c: Any, column: ros1_messages.MessageColumn,
                     calls: list[tuple[bytes, np.ndarray, np.ndarray]] = calls) -> None:
                calls.append((column.joined(), column.sizes, column.times))
                # each message's bytes where its span says (the buffer is only valid now)
                assert b"".join(bytes(column.buffer[s:e]) for s, e in column.spans.tolist()
                                ) == calls[-1][0]

            rows = _ours(reader, ["/text", "/fixed", "/tied"], {conn.id: sink})
            everything = _rosbags(path, ["/text", "/fixed", "/tied"])
            assert rows == [m for m in everything if m[0] != column]
            got = []
            for data, sizes, times in calls:
                assert len(sizes) == len(times) > 0 and sum(sizes) == len(data)
                ends = np.cumsum(sizes)
                got += [(column, int(t), data[e - s:e])
                        for t, s, e in zip(times, sizes, ends, strict=True)]
            mine = [m for m in everything if m[0] == column]
            assert sorted(got, key=lambda m: m[1]) == mine  # each once; stable by time
            assert (got == mine) == (not backwards)  # chunk by chunk, in time when in order


def test_a_damaged_record_raises_rosbags_error_after_the_same_messages(tmp_path: Path) -> None:
    path = _write(tmp_path / "three.bag")
    with Reader(path) as plain:
        conn = next(c for c in plain.connections if c.topic == "/fixed")
        entry = list(plain.indexes[conn.id])[100]
        start = plain.chunks[entry.chunk_pos].datapos + entry.offset
    data = bytearray(path.read_bytes())
    op = data.index(b"op=\x02", start)  # the 101st /fixed message's record header
    assert op - start < 40
    data[op + 3] = 0x05  # a chunk info's op, not message data
    path.write_bytes(bytes(data))

    def read(messages: Iterator[tuple[Any, int, Any]]) -> tuple[list[tuple[int, bytes]], str]:
        got = []
        with pytest.raises(ReaderError) as err:
            for _, t, raw in messages:
                got.append((t, bytes(raw)))
        return got, str(err.value)

    with Reader(path) as plain:
        expected = read(plain.messages())
    with _arrays(path) as reader:
        assert read(ros1_messages.messages(reader, reader.connections)) == expected
    assert len(expected[0]) > 100 and "message data" in expected[1]


def test_a_reader_with_rosbags_lists_is_not_read(tmp_path: Path) -> None:
    path = _write(tmp_path / "three.bag", n=30)
    with Reader(path) as plain:
        assert not ros1_messages.can_read(plain)
    assert not ros1_messages.can_read(object())

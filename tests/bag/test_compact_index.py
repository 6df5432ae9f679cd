"""rosbags' ROS 1 index in arrays (``bag.compact_index``): a compacted reader gives the same
messages, in the same order, as rosbags' own, and its index takes 24 bytes a message."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader

from contact_viewer.bag import compact_index as compact
from contact_viewer.bag.open import open_bag
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth


@contextlib.contextmanager
def _opened(path: Path, *, compacted: bool) -> Iterator[tuple[Any, int]]:
    with AnyReader([path]) as reader:
        n = compact.compact_index(reader.readers[0], from_messages=0) if compacted else 0
        yield reader, n


def _messages(reader: Any, **kwargs: Any) -> list[tuple[str, int, bytes]]:
    return [(conn.topic, t, bytes(raw)) for conn, t, raw in reader.messages(**kwargs)]


def test_a_compacted_reader_gives_rosbags_own_messages(ros1_bag: BagTruth) -> None:
    with _opened(ros1_bag.path, compacted=False) as (plain, _), \
            _opened(ros1_bag.path, compacted=True) as (small, n):
        inner = small.readers[0]
        assert n == plain.message_count > 0
        assert all(isinstance(v, compact.CompactIndex) for v in inner.indexes.values())
        assert sum(v.nbytes for v in inner.indexes.values()) == 24 * n
        assert inner.chunks == plain.readers[0].chunks  # equal records, new objects
        everything = _messages(plain)
        assert _messages(small) == everything and len({t for t, _, _ in everything}) >= 3
        # several topics merged in time order, a subset, and a window of time
        some = [c for c in small.connections if c.topic == ros1_bag.audio_topic]
        same = [c for c in plain.connections if c.topic == ros1_bag.audio_topic]
        assert _messages(small, connections=some) == _messages(plain, connections=same)
        times = sorted(t for _, t, _ in everything)
        lo, hi = times[len(times) // 3], times[2 * len(times) // 3]
        assert (_messages(small, start=lo, stop=hi) == _messages(plain, start=lo, stop=hi)
                != [])


def test_a_small_bag_and_another_reader_are_left_as_they_are(ros1_bag: BagTruth) -> None:
    with _opened(ros1_bag.path, compacted=False) as (reader, _):
        inner = reader.readers[0]
        count = reader.message_count
        assert compact.compact_index(inner, from_messages=count + 1) == 0
        assert all(isinstance(v, list) for v in inner.indexes.values())
    assert compact.compact_index(object(), from_messages=0) == 0
    # rosbags' lists, but of entries not as described
    odd = type("Odd", (), {"indexes": {1: [(1, 2, 3)]}, "chunks": {2: (10, 20, bytes)}})()
    assert compact.compact_index(odd, from_messages=0) == 0
    assert odd.indexes == {1: [(1, 2, 3)]}


def _rosbags_lists(path: Path) -> tuple[dict[int, list[Any]], list[tuple[int, str, int]]]:
    with Reader(path) as plain:
        return ({k: list(v) for k, v in plain.indexes.items()},
                [(c.id, c.topic, c.msgcount) for c in plain.connections])


@pytest.mark.parametrize("rosbags_reads", [False, True], ids=["numpy", "rosbags-records"])
def test_an_index_read_as_arrays_is_rosbags_own(
        ros1_bag: BagTruth, rosbags_reads: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """Read with numpy, or each record handed to rosbags (a record not as expected): the
    same entries, in the same order, and the same message counts as rosbags' lists."""
    if rosbags_reads:
        monkeypatch.setattr(compact, "_index_header", lambda head: None)
    indexes, connections = _rosbags_lists(ros1_bag.path)
    reader = Reader(ros1_bag.path)
    assert compact.read_index_as_arrays(reader)
    with reader:
        n = compact.compact_index(reader)
        assert n == sum(len(v) for v in indexes.values()) > 0
        assert [(c.id, c.topic, c.msgcount) for c in reader.connections] == connections
        for conn, entries in indexes.items():
            index = reader.indexes[conn]
            assert isinstance(index, compact.CompactIndex) and index.nbytes == 24 * len(index)
            # IndexData compares by time only: compare the fields
            assert [tuple(e) for e in index] == [tuple(e) for e in entries]
    assert not compact.read_index_as_arrays(object())


def test_open_bag_reads_the_index_as_arrays_and_the_bag_the_same(
        ros1_bag: BagTruth, monkeypatch: pytest.MonkeyPatch) -> None:
    """``open_bag``'s reader (index in arrays, any length) against rosbags' own reading of
    the same bag (its lists, its ``messages``)."""
    with open_bag(ros1_bag.path) as opened:
        reader: Any = opened.reader
        assert all(isinstance(v, compact.CompactIndex) for v in reader.readers[0].indexes.values())
        counts = [(c.topic, c.msgcount) for c in reader.connections]
    with AnyReader([ros1_bag.path]) as plain:
        assert counts == [(c.topic, c.msgcount) for c in plain.connections]
    after = read_bag(ros1_bag.path)
    monkeypatch.setattr(compact, "read_index_as_arrays", lambda reader: False)
    monkeypatch.setattr(compact, "COMPACT_FROM_MESSAGES", 10**9)
    with open_bag(ros1_bag.path) as opened:
        assert all(isinstance(v, list) for v in opened.reader.readers[0].indexes.values())  # type: ignore[attr-defined]
    before = read_bag(ros1_bag.path)
    assert before.audio is not None and after.audio is not None
    np.testing.assert_array_equal(after.audio.samples, before.audio.samples)
    assert before.wrench is not None and after.wrench is not None
    np.testing.assert_array_equal(after.wrench.values, before.wrench.values)
    np.testing.assert_array_equal(after.wrench.t_ns, before.wrench.t_ns)
    np.testing.assert_array_equal(after.image_times_ns, before.image_times_ns)
    assert after.topics == before.topics

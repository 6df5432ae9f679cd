"""A bag copied message by message with some messages changed: what a recorder may do that
the synthetic writer does not (a rate change mid-bag, another format, a second topic)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

#: (topic, index of the message on its topic, message) -> the (topic, message) pairs to write.
Edit = Callable[[str, int, Any], list[tuple[str, Any]]]


def edit_bag(src: Path, dst: Path, edit: Edit) -> Path:
    """Copy ``src`` to ``dst`` (same storage), each message replaced by what ``edit`` returns
    (same receive time; a new topic gets the message type of the topic it came from)."""
    with AnyReader([src]) as reader:
        store = reader.typestore
        is2 = reader.is2
        writer: Any = (Writer2(dst, version=9, storage_plugin=StoragePlugin.MCAP) if is2
                       else Writer1(dst))
        serialize = store.serialize_cdr if is2 else store.serialize_ros1
        counts: dict[str, int] = {}
        with writer:
            conns: dict[str, Any] = {}
            for conn, t_ns, raw in reader.messages():
                k = counts.get(conn.topic, 0)
                counts[conn.topic] = k + 1
                for topic, msg in edit(conn.topic, k, reader.deserialize(raw, conn.msgtype)):
                    if topic not in conns:
                        conns[topic] = writer.add_connection(topic, conn.msgtype, typestore=store)
                    writer.write(conns[topic], t_ns, serialize(msg, conn.msgtype))
    return dst

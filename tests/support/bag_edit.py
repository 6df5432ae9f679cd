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

from contact_viewer.bag.msgdefs import register_msg_texts

#: (topic, index of the message on its topic, message) -> the (topic, message) pairs to write,
#: or (topic, message, message type) for a message of another type.
Edit = Callable[[str, int, Any], list[tuple[Any, ...]]]


def edit_bag(src: Path, dst: Path, edit: Edit, types: dict[str, str] | None = None) -> Path:
    """Copy ``src`` to ``dst`` (same storage), each message replaced by what ``edit`` returns
    (same receive time; a new topic gets the message type of the topic it came from unless
    given). ``types``: more ``type name -> .msg text`` the edits write."""
    with AnyReader([src]) as reader:
        store = reader.typestore
        if types:
            register_msg_texts(store, types)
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
                for topic, msg, *given in edit(conn.topic, k,
                                               reader.deserialize(raw, conn.msgtype)):
                    msgtype = given[0] if given else conn.msgtype
                    if topic not in conns:
                        conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
                    writer.write(conns[topic], t_ns, serialize(msg, msgtype))
    return dst

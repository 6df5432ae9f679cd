"""streams.camera: a ROS 1 chunk's CompressedImage messages read at once with numpy, checked
against rosbags' own deserialize (the oracle), and the chunks it must leave to the one-by-one
reading (None)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from contact_viewer.bag import ros1_messages
from contact_viewer.bag.open import open_bag
from contact_viewer.streams.camera import CameraReader, hand_over
from contact_viewer.streams.images import decode_compressed_image
from contact_viewer.streams.types import EncodedFrames, ImageFrame

COMPRESSED = "sensor_msgs/msg/CompressedImage"
T0 = 1_600_000_000_000_000_000
_TOPIC = "/cam/compressed"


def _picture(k: int, fmt: str = "JPEG") -> bytes:
    """A real JPEG / PNG of a noisy 160x120 picture (its size differs from frame to
    frame)."""
    rng = np.random.default_rng(k)
    pixels = rng.integers(0, 256, (120, 160, 3), np.uint8) // (1 + k % 4)
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format=fmt, **({"quality": 60 + k % 30}
                                                      if fmt == "JPEG" else {}))
    return out.getvalue()


def _write(path: Path, frames: list[tuple[str, bytes, str]], *, store: Typestore | None = None,
           msgtype: str = COMPRESSED, tail: bytes = b"") -> Path:
    """A ROS 1 bag of one camera topic: (format, picture, frame_id) a message, 30 fps;
    ``tail`` appended to every serialized message."""
    store = store or get_typestore(Stores.ROS1_NOETIC)
    types = store.types
    with Writer(path) as writer:
        conn = writer.add_connection(_TOPIC, msgtype, typestore=store)
        for k, (fmt, data, frame_id) in enumerate(frames):
            t_ns = T0 + k * 33_333_333
            stamp_ns = t_ns - 7_000_000 - k  # the stamp: not the receive time
            stamp = types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                         nanosec=stamp_ns % 10**9)
            header = types["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id=frame_id)
            msg = types[msgtype](header=header, format=fmt,
                                 data=np.frombuffer(data, np.uint8))
            writer.write(conn, t_ns, bytes(store.serialize_ros1(msg, msgtype)) + tail)
    return path


Chunks = list[tuple[Any, ros1_messages.MessageColumn]]


def _chunks(path: Path) -> tuple[CameraReader, Chunks]:
    """Each chunk's camera messages as ``bag.ros1_messages`` hands them over (copied: the
    chunk's buffer is reused), and a CameraReader of the bag's definitions."""
    got: list[tuple[Any, ros1_messages.MessageColumn]] = []

    def sink(conn: Any, column: ros1_messages.MessageColumn) -> None:
        got.append((conn, ros1_messages.MessageColumn(bytes(column.buffer), column.spans,
                                                      column.times)))

    with open_bag(path) as opened:
        reader = opened.reader.readers[0]
        assert ros1_messages.can_read(reader)
        conn = next(c for c in reader.connections if c.topic == _TOPIC)
        assert not list(ros1_messages.messages(reader, [conn], {conn.id: sink}))
        cameras = CameraReader(opened.reader.typestore.fielddefs, False,
                               opened.reader.deserialize)
    return cameras, got


def _rosbags(path: Path) -> list[Any]:
    """The camera messages as rosbags reads and deserializes them (the oracle)."""
    with AnyReader([path]) as reader:
        return [reader.deserialize(raw, conn.msgtype)
                for conn, _, raw in reader.messages(connections=reader.connections)]


@pytest.mark.parametrize("fmt", ["JPEG", "PNG"])
def test_a_chunk_of_pictures_reads_as_rosbags_deserializes_it(tmp_path: Path, fmt: str) -> None:
    """Stamps and picture bytes of every message, in order, as rosbags' deserialize gives
    them; frame_ids of different lengths in one chunk; several chunks (1 MiB each)."""
    pictures = [_picture(k, fmt) for k in range(300)]
    frames = [("rgb8; jpeg compressed bgr8" if fmt == "JPEG" else "png", p, "cam" + "x" * (k % 5))
              for k, p in enumerate(pictures)]
    path = _write(tmp_path / "pictures.bag", frames)
    cameras, chunks = _chunks(path)
    oracle = _rosbags(path)
    assert len(chunks) >= 2
    stamps: list[int] = []
    blobs: list[bytes] = []
    for conn, column in chunks:
        read = cameras.column(column, conn.msgtype)
        assert read is not None
        assert read.media_type == f"image/{fmt.lower()}"
        stamps += read.stamps_ns.tolist()
        blobs += [bytes(column.buffer[s:e]) for s, e in read.spans.tolist()]
    assert blobs == [bytes(m.data) for m in oracle] == pictures
    assert stamps == [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in oracle]


def _not_jpeg(k: int) -> bytes:
    return b"qoif" + bytes(20 + k)


CASES: dict[str, tuple[list[tuple[str, bytes, str]], bytes]] = {
    "JPEG and PNG": ([("jpeg", _picture(0), "c"), ("png", _picture(1, "PNG"), "c")], b""),
    "two formats": ([("jpeg", _picture(0), "c"), ("rgb8; jpeg compressed bgr8", _picture(1),
                                                  "c")], b""),
    "compressedDepth": ([("16UC1; compressedDepth", _picture(k), "c") for k in range(3)], b""),
    "QOI": ([("qoi; rgb8", _not_jpeg(k), "c") for k in range(3)], b""),
    "one not a picture": ([("jpeg", _picture(0), "c"), ("jpeg", _not_jpeg(1), "c")], b""),
    "bytes after the data": ([("jpeg", _picture(k), "c") for k in range(3)], b"\0"),
    "an empty picture": ([("jpeg", _picture(0), "c"), ("jpeg", b"", "c")], b""),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_chunk_not_all_alike_is_left_to_the_one_by_one_reading(tmp_path: Path,
                                                                 case: str) -> None:
    frames, tail = CASES[case]
    cameras, chunks = _chunks(_write(tmp_path / "odd.bag", frames, tail=tail))
    assert [cameras.column(column, conn.msgtype) for conn, column in chunks] == [None]


def test_another_definition_or_ros2_is_not_read_as_a_column(tmp_path: Path) -> None:
    """Only the layout of a ROS 1 CompressedImage is read: a type of that name with its
    fields in another order is not, nor anything under CDR."""
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register({"my_msgs/msg/CompressedImage": ([], [
        ("format", (1, ("string", 0))),
        ("header", (2, "std_msgs/msg/Header")),
        ("data", (4, ((1, ("uint8", 0)), 0))),
    ])})
    path = _write(tmp_path / "mine.bag", [("jpeg", _picture(k), "c") for k in range(3)],
                  store=store, msgtype="my_msgs/msg/CompressedImage")
    cameras, chunks = _chunks(path)
    assert [cameras.column(column, conn.msgtype) for conn, column in chunks] == [None]
    plain = _write(tmp_path / "plain.bag", [("jpeg", _picture(k), "c") for k in range(3)])
    cameras, chunks = _chunks(plain)
    cdr = CameraReader(cameras.defs, True, cameras.deserialize)
    assert [cdr.column(column, conn.msgtype) for conn, column in chunks] == [None]
    assert all(cameras.column(column, conn.msgtype) is not None for conn, column in chunks)


def test_hand_over_gives_a_plain_sink_the_frames_decode_gives() -> None:
    """A sink without ``add_encoded`` gets one ImageFrame a frame, as
    ``decode_compressed_image`` makes it; one with it gets the frames at once."""
    pictures = [_picture(k) for k in range(3)]
    buffer = b"".join(b"hd" + p for p in pictures)
    ends = np.cumsum([2 + len(p) for p in pictures])
    spans = np.stack([ends - np.array([len(p) for p in pictures]), ends], axis=1)
    frames = EncodedFrames("/c", ros1_messages.MessageColumn(
        buffer, spans, np.array([5, 6, 7], np.int64)), "image/jpeg")
    plain: list[ImageFrame] = []
    hand_over(plain.append, frames)
    assert plain == [decode_compressed_image(data=p, fmt="jpeg", t_ns=t, topic="/c")
                     for p, t in zip(pictures, [5, 6, 7], strict=True)]

    class Columns:
        def __init__(self) -> None:
            self.given: list[EncodedFrames] = []

        def __call__(self, frame: ImageFrame) -> None:
            raise AssertionError("given one frame")

        def add_encoded(self, frames: EncodedFrames) -> None:
            self.given.append(frames)

    columns = Columns()
    hand_over(columns, frames)
    assert columns.given == [frames]

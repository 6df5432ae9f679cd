"""Camera messages to frames: one message at a time, or a chunk's compressed frames at once.

:class:`CameraReader` turns one serialized camera message into an :class:`ImageFrame`; of a
CompressedImage it reads only the fields a frame needs, without rosbags' deserialize (~15 µs
a frame: 0.4 s of a 15-minute bag's view). :meth:`CameraReader.column` reads a ROS 1 chunk's
CompressedImage messages of one topic (``bag.ros1_messages.MessageColumn``) with numpy:
each one's header stamp and where its picture's bytes are, so a 30 fps camera's frames cost
no Python object each. It answers only for the layout a ROS 1 CompressedImage has (its
definition walked by :class:`~.rawmsg.FieldReader`: seq, stamp, frame_id, format, data), every
message of the chunk ending where its data ends, one ``format`` for all and every picture
a JPEG (or every one a PNG); anything else is None, and the caller reads the messages one at
a time (the same frames, or their errors).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.bag.ros1_messages import MessageColumn
from contact_viewer.errors import StreamError
from contact_viewer.streams.images import (
    JPEG_MAGIC,
    PNG_MAGIC,
    decode_compressed_image,
    decode_raw_image,
    parse_compressed_format,
)
from contact_viewer.streams.rawmsg import FieldReader, Unreadable
from contact_viewer.streams.types import EncodedFrames, FrameColumnSink, ImageFrame
from contact_viewer.units import NS_PER_S

__all__ = ["CameraReader", "CompressedColumn", "hand_over", "stamp_ns"]

_COMPRESSED_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "format", "data")
#: The steps a ROS 1 CompressedImage is walked by (FieldReader's kinds and sizes): header
#: seq, stamp sec and nanosec, frame_id; format; data. Only this layout is read as a column.
_ROS1_COMPRESSED_STEPS = (("prim", 4), ("prim", 4), ("prim", 4), ("string", 0),
                          ("string", 0), ("seq", 1))
# Offsets in a message of that layout: the stamp, then frame_id's length.
_SEC_AT, _NSEC_AT, _FRAME_ID_AT = 4, 8, 12
_MEDIA_BY_MAGIC = ((JPEG_MAGIC, "image/jpeg"), (PNG_MAGIC, "image/png"))


def stamp_ns(msg: Any) -> int | None:
    """A message's header stamp, ns (None without a header)."""
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return int(header.stamp.sec) * NS_PER_S + int(header.stamp.nanosec)


@dataclass(frozen=True)
class CompressedColumn:
    """A chunk's compressed frames of one topic, as :meth:`CameraReader.column` read them.

    Attributes:
        stamps_ns: shape (n,), int64: each one's header stamp, ns (on the camera's clock).
        spans: shape (n, 2), int64: where each picture's bytes are in the column's buffer.
        media_type: ``image/jpeg`` or ``image/png``, the same for all.
    """

    stamps_ns: npt.NDArray[np.int64]
    spans: npt.NDArray[np.int64]
    media_type: str


class CameraReader:
    """Camera messages to frames, for ``streams.read``'s passes; a frame that cannot be
    decoded is counted and skipped (one bad frame must not hide the rest of the bag)."""

    def __init__(self, defs: Any, is2: bool, deserialize: Callable[[bytes, str], Any]) -> None:
        self.defs, self.is2, self.deserialize = defs, is2, deserialize
        self._readers: dict[str, FieldReader | None] = {}
        self.bad: dict[str, int] = {}
        self.first_bad: dict[str, str] = {}

    def _reader(self, msgtype: str) -> FieldReader | None:
        if msgtype not in self._readers:
            try:
                self._readers[msgtype] = FieldReader(msgtype, self.defs, _COMPRESSED_FIELDS,
                                                     self.is2)
            except Unreadable:
                self._readers[msgtype] = None
        return self._readers[msgtype]

    def message(self, raw: bytes, msgtype: str) -> Any:
        """The message (with ``header``, and ``format`` and ``data`` or an Image's fields)."""
        if msgtype.endswith("CompressedImage"):
            fields_reader = self._reader(msgtype)
            fields = fields_reader.read(raw) if fields_reader is not None else None
            if fields is not None:
                return _CompressedFrame(fields)
        return self.deserialize(raw, msgtype)

    def frame(self, msg: Any, msgtype: str, t_ns: int, topic: str) -> ImageFrame | None:
        """The frame, or None when it cannot be decoded (counted)."""
        try:
            return _decode_frame(msg, msgtype, t_ns, topic)
        except StreamError as err:
            self.bad[topic] = self.bad.get(topic, 0) + 1
            self.first_bad.setdefault(topic, err.message)
            return None

    def column(self, column: MessageColumn, msgtype: str) -> CompressedColumn | None:
        """A ROS 1 chunk's CompressedImage messages of one topic read at once, or None when
        they are not all as the module says (read them with :meth:`message`)."""
        if self.is2 or not msgtype.endswith("CompressedImage") or not column.times.size:
            return None
        fields_reader = self._reader(msgtype)
        if fields_reader is None or tuple(
                (s.kind, s.size) for s in fields_reader.steps) != _ROS1_COMPRESSED_STEPS:
            return None
        return _compressed_column(np.frombuffer(column.buffer, np.uint8), column.spans)

    def warnings(self, path: Path) -> list[str]:
        return [f"{path}: skipped {n_bad} frame(s) of {topic} that could not be decoded "
                f"(first: {self.first_bad[topic]})" for topic, n_bad in self.bad.items()]


def _compressed_column(buf: npt.NDArray[np.uint8], spans: npt.NDArray[np.int64]
                       ) -> CompressedColumn | None:
    starts, ends = spans[:, 0], spans[:, 1]

    def u32(at: npt.NDArray[np.int64], dtype: str = "<u4") -> npt.NDArray[np.int64] | None:
        """The 4-byte integers at ``at``, or None when one would read past its message."""
        if np.any(at + 4 > ends):
            return None
        return np.ascontiguousarray(buf[at[:, None] + np.arange(4)]).view(dtype)[:, 0].astype(
            np.int64)

    frame_id = u32(starts + _FRAME_ID_AT)
    if frame_id is None:
        return None
    format_at = starts + _FRAME_ID_AT + 4 + frame_id
    format_len = u32(format_at)
    if format_len is None or np.any(format_len != format_len[0]):
        return None
    data_len_at = format_at + 4 + format_len
    data_len = u32(data_len_at)
    if data_len is None:
        return None
    data_at = data_len_at + 4
    if np.any(data_at + data_len != ends):
        return None
    width = int(format_len[0])
    formats = buf[format_at[:, None] + 4 + np.arange(width)]
    if not np.array_equal(formats, np.broadcast_to(formats[:1], formats.shape)):
        return None
    fmt = formats[0].tobytes().decode("utf-8", "replace")
    if parse_compressed_format(fmt)[1] == "compresseddepth":
        return None
    media_type = None
    for magic, media in _MEDIA_BY_MAGIC:
        if np.all(data_len >= len(magic)) and np.array_equal(
                buf[data_at[:, None] + np.arange(len(magic))],
                np.broadcast_to(np.frombuffer(magic, np.uint8), (data_at.size, len(magic)))):
            media_type = media
            break
    sec, nsec = u32(starts + _SEC_AT, "<i4"), u32(starts + _NSEC_AT)
    if media_type is None or sec is None or nsec is None:
        return None
    return CompressedColumn(sec * NS_PER_S + nsec, np.stack([data_at, ends], axis=1), media_type)


def hand_over(sink: Callable[[ImageFrame], None], frames: EncodedFrames) -> None:
    """Give ``frames`` to a frame sink: at once when it takes them so
    (:class:`FrameColumnSink`), else one :class:`ImageFrame` each (its bytes copied)."""
    if isinstance(sink, FrameColumnSink):
        sink.add_encoded(frames)
        return
    for t_ns, picture in frames.pictures.messages():
        sink(ImageFrame(t_ns=t_ns, topic=frames.topic, encoded=picture,
                        media_type=frames.media_type))


class _CompressedFrame:
    """What :func:`_decode_frame` and :func:`stamp_ns` read of a CompressedImage, from the
    fields a :class:`FieldReader` gave."""

    def __init__(self, fields: dict[str, Any]) -> None:
        self.header = SimpleNamespace(stamp=SimpleNamespace(
            sec=fields["header.stamp.sec"], nanosec=fields["header.stamp.nanosec"]))
        self.format = fields["format"]
        self.data = fields["data"]


def _decode_frame(msg: Any, msgtype: str, t_ns: int, topic: str) -> ImageFrame:
    if msgtype.endswith("CompressedImage"):
        return decode_compressed_image(data=msg.data, fmt=msg.format, t_ns=t_ns, topic=topic)
    return decode_raw_image(data=msg.data, encoding=msg.encoding, height=int(msg.height),
                            width=int(msg.width), step=int(msg.step),
                            is_bigendian=bool(msg.is_bigendian), t_ns=t_ns, topic=topic)

"""One pass over a bag: audio and force collected, camera frames streamed to a sink.

Frames are never all held in memory: each is handed to ``frame_sink`` as it is read (the
viewer compresses and logs it). Audio samples are handed to ``audio_sink`` in blocks as soon
as their format is known, so a viewer can show the first seconds of a long bag early.

Audio of every recorder family (:mod:`contact_viewer.bag.audio_sources`) is read by
:class:`~.audio_input.AudioInput`. Time bases (``ReadOptions.clock``): bag receive times, or
header stamps. Audio sample ``i`` is at ``t0 + i / rate`` with ``t0`` from the first audio
message (see :mod:`contact_viewer.streams.audio` for what that time marks). Header stamps
more than :data:`FOREIGN_CLOCK_S` from their messages' receive times are on another clock (e.g.
``audio_capture``'s GStreamer pipeline clock, seconds since boot): they are anchored to the
bag clock at the stream's first receive time, keeping their spacing, with a warning.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.bag import ros1_messages
from contact_viewer.bag.open import open_bag
from contact_viewer.bag.roles import StreamRoles, detect_roles
from contact_viewer.bag.ros1_messages import ColumnSink, MessageColumn
from contact_viewer.errors import BagError
from contact_viewer.streams.audio_input import AudioInput
from contact_viewer.streams.camera import CameraReader, hand_over, stamp_ns
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.raw import WrenchCollector, header_stamp_ns
from contact_viewer.streams.reading_check import ReadingCheck
from contact_viewer.streams.stamps import FOREIGN_CLOCK_S, foreign_clock_note
from contact_viewer.streams.types import (
    BagData,
    EncodedFrames,
    ImageFrame,
    TopicStats,
    WrenchStream,
)
from contact_viewer.units import NS_PER_S

FrameSink = Callable[[ImageFrame], None]
#: Called with (index of the block's first sample, samples (k, channels), sample rate Hz, t0 ns).
AudioSink = Callable[[int, npt.NDArray[np.float32], int, int], None]

_AUDIO_BLOCK_MESSAGES = 64  # hand audio on every ~1.5-3 s (typical 1024-sample messages)

__all__ = ["FOREIGN_CLOCK_S", "AudioSink", "FrameSink", "FramesRead", "clock_anchor", "read_bag",
           "read_frames"]


def _drift_warning(kind: str, receive: Sequence[int] | npt.NDArray[np.int64],
                   header: Sequence[int] | npt.NDArray[np.int64], period_s: float
                   ) -> str | None:
    """Warn when receive time minus header stamp varies by more than one frame period."""
    if len(receive) < 2 or period_s <= 0:
        return None
    offsets = (np.asarray(receive, np.int64) - np.asarray(header, np.int64)) / NS_PER_S
    spread = float(offsets.max() - offsets.min())
    median = float(np.median(offsets))
    if spread > period_s or abs(median) > period_s:
        return (f"{kind}: receive time and header stamp differ by {median * 1e3:.1f} ms "
                f"(median) and vary by {spread * 1e3:.1f} ms, more than a frame period "
                f"({period_s * 1e3:.1f} ms); choose the clock with --clock receive|header")
    return None


def read_bag(
    path: Path,
    options: ReadOptions | None = None,
    *,
    frame_sink: FrameSink | None = None,
    audio_sink: AudioSink | None = None,
    roles_sink: Callable[[StreamRoles], None] | None = None,
    start_sink: Callable[[int], None] | None = None,
    keep_audio: bool = True,
) -> BagData:
    """Read a bag's audio, force and camera frames in one pass.

    Args:
        path: ROS 1 .bag, ROS 2 bag folder, .mcap or .db3.
        options: topics, fallback audio format and clock.
        frame_sink: receives every camera frame (all cameras), decoded or still compressed.
            Without one, frames are not decoded at all (only their times are kept).
        audio_sink: receives audio blocks as they are decoded.
        roles_sink: told the chosen topics before the pass (e.g. to lay out the viewer).
        start_sink: told the bag's start (its first message's time, ns: ``BagData.start_ns``)
            before the pass (the viewer times everything it logs from it).
        keep_audio: False: the audio is decoded and counted (its format, duration and
            warnings) but its samples are not kept (``AudioStream.kept``; ``info``) nor
            handed to ``audio_sink``.

    Raises:
        BagError: the bag cannot be opened or holds no messages.
        StreamError: a stream cannot be decoded (e.g. mp3-coded audio).
    """
    options = options or ReadOptions()
    with open_bag(Path(path)) as opened:
        reader: Any = opened.reader
        warnings = list(opened.warnings)
        connections = list(reader.connections)
        topic_types = {c.topic: c.msgtype for c in connections}
        defs = reader.typestore.fielddefs
        roles = detect_roles(topic_types.items(), options.topics, defs)
        warnings += list(roles.notes)
        if roles_sink is not None:
            roles_sink(roles)
        if reader.message_count == 0:
            raise BagError("bag has no messages", path=path)
        # rosbags' end_time is exclusive (the last message's time + 1 ns).
        start_ns, end_ns = int(reader.start_time), int(reader.end_time) - 1
        if start_sink is not None:
            start_sink(start_ns)

        wanted_topics = {roles.audio, roles.audio_info, roles.wrench, *roles.cameras} - {None}
        wanted = [c for c in connections if c.topic in wanted_topics]
        is2 = bool(reader.is2)
        audio_in = (AudioInput(roles, defs, is2, reader.deserialize, options, start_ns, warnings)
                    if roles.audio else None)
        audio = audio_in.assembler if audio_in is not None else None
        if audio is not None:  # its reading is checked at the first seconds
            audio.keep = keep_audio
            audio.expected_messages = sum(c.msgcount for c in connections
                                          if c.topic == roles.audio)
            assert roles.audio_match is not None
            audio.expect_info = roles.audio_info is not None
            audio.check = ReadingCheck(
                path=Path(path), given_format=options.audio_format_name,
                given_rate=options.audio_rate, given_channels=options.audio_channels,
                force=options.force_reading, coding=roles.audio_match.coding or None)
        use_header = options.clock == "header"
        # Per topic: bag clock minus header clock, for header stamps on another clock.
        anchors: dict[str, int] = {}
        # int64 arrays, not lists (8 bytes a frame, not ~40: 13 MB less an hour at 30 fps)
        image_times: dict[str, array[int]] = {t: array("q") for t in roles.cameras}
        image_recv: array[int] = array("q")
        image_hdr: array[int] = array("q")
        # Force: compact arrays (a list of tuples costs ~200 bytes a sample, 180 MB an hour
        # at 250 Hz; these 8 bytes a value), parsed in blocks.
        wrench: WrenchCollector | None = None
        if roles.wrench is not None:
            wrench_type = topic_types[roles.wrench]

            def wrench_fallback(raw: bytes) -> tuple[int | None, tuple[float, ...]]:
                msg = reader.deserialize(raw, wrench_type)
                w = getattr(msg, "wrench", msg)
                return stamp_ns(msg), (w.force.x, w.force.y, w.force.z,
                                        w.torque.x, w.torque.y, w.torque.z)

            wrench = WrenchCollector(is2, wrench_type.endswith("Stamped"), wrench_fallback)
        counts: dict[str, int] = {}
        first_seen: dict[str, int] = {}
        last_seen: dict[str, int] = {}
        pending_blocks = 0
        decode_frames = frame_sink is not None

        def flush_audio() -> None:
            assert audio is not None
            if audio_sink is None or not audio.settled:
                return  # the AudioInfo has not arrived or the reading is not checked yet
            first_index, block = audio.decode_new()
            t0_ns = audio.t0_ns
            if block.size and t0_ns is not None:
                audio_sink(first_index, block, audio.format.sample_rate, t0_ns)

        def on_bag_clock(topic: str, what: str, t_ns: int, stamp: int | None) -> int | None:
            """A header stamp on the bag clock: anchored when the topic's clock is foreign
            (warned about when the stamps are used, under --clock header)."""
            if stamp is None:
                return None
            if topic not in anchors:
                offset = t_ns - stamp
                anchors[topic] = clock_anchor(t_ns, stamp)
                if anchors[topic] and use_header:
                    warnings.append(foreign_clock_note(
                        what, offset, "placed on the bag clock at the first message's receive "
                        "time, keeping the stamps' spacing"))
            return stamp + anchors[topic]

        cameras = CameraReader(defs, is2, reader.deserialize)

        def damaged(err: Exception) -> None:
            warnings.append(f"{path}: stopped reading at a damaged chunk ({err}); "
                            "showing the messages before it")

        def seen(topic: str, times: npt.NDArray[np.int64]) -> None:
            counts[topic] = counts.get(topic, 0) + int(times.size)
            lo, hi = int(times.min()), int(times.max())
            first_seen[topic] = min(first_seen.get(topic, lo), lo)
            last_seen[topic] = max(last_seen.get(topic, hi), hi)

        def wrench_block(conn: Any, column: MessageColumn) -> None:
            """A chunk's force messages at once (``bag.ros1_messages``)."""
            assert wrench is not None
            seen(conn.topic, column.times)
            try:
                wrench.add_many(column.joined(), column.sizes, column.times)
            except KeyError as err:
                raise BagError(f"cannot decode {conn.topic} ({conn.msgtype}): unknown type "
                               f"{err}", path=path) from err

        def camera_message(conn: Any, t_ns: int, raw: bytes) -> None:
            topic = conn.topic
            msg = cameras.message(raw, conn.msgtype) if decode_frames else None
            stamp = (stamp_ns(msg) if msg is not None else
                     header_stamp_ns(raw, is2) if (use_header or topic == roles.image)
                     else None)
            stamp = on_bag_clock(topic, f"camera {topic}", t_ns, stamp)
            frame_ns = stamp if (use_header and stamp is not None) else t_ns
            image_times[topic].append(frame_ns)
            if topic == roles.image and stamp is not None:
                image_recv.append(t_ns)
                image_hdr.append(stamp)
            if frame_sink is not None and msg is not None:
                frame = cameras.frame(msg, conn.msgtype, frame_ns, topic)
                if frame is not None:
                    frame_sink(frame)

        def camera_block(conn: Any, column: MessageColumn) -> None:
            """A chunk's frames of one camera at once (``bag.ros1_messages``): as
            :func:`camera_message` would read them one by one, which reads those of a chunk
            :meth:`CameraReader.column` does not."""
            topic = conn.topic
            seen(topic, column.times)
            frames = cameras.column(column, conn.msgtype)
            if frames is None:
                try:
                    for t_ns, raw in column.messages():
                        camera_message(conn, t_ns, raw)
                except KeyError as err:
                    raise BagError(f"cannot decode {topic} ({conn.msgtype}): unknown type "
                                   f"{err}", path=path) from err
                return
            recv = column.times
            stamps = None
            if decode_frames or use_header or topic == roles.image:
                on_bag_clock(topic, f"camera {topic}", int(recv[0]), int(frames.stamps_ns[0]))
                stamps = frames.stamps_ns + anchors[topic]
            frame_ns = stamps if (use_header and stamps is not None) else recv
            image_times[topic].frombytes(frame_ns.astype(np.int64).tobytes())
            if topic == roles.image and stamps is not None:
                image_recv.frombytes(recv.astype(np.int64).tobytes())
                image_hdr.frombytes(stamps.astype(np.int64).tobytes())
            if frame_sink is not None:
                hand_over(frame_sink, EncodedFrames(topic, MessageColumn(
                    column.buffer, frames.spans, frame_ns), frames.media_type))

        columns: dict[int, ColumnSink] = {
            c.id: wrench_block for c in wanted if c.topic == roles.wrench and wrench is not None}
        columns |= {c.id: camera_block for c in wanted if c.topic in image_times
                    and c.msgtype.endswith("CompressedImage")}
        for conn, t_ns, raw in _intact_messages(reader, wanted, damaged, columns):
            topic = conn.topic
            counts[topic] = counts.get(topic, 0) + 1
            first_seen.setdefault(topic, t_ns)
            last_seen[topic] = t_ns
            try:
                if topic == roles.audio and audio_in is not None:
                    audio_in.add_audio(raw, t_ns)
                    pending_blocks += 1
                    if pending_blocks >= _AUDIO_BLOCK_MESSAGES:
                        pending_blocks = 0
                        flush_audio()
                elif topic == roles.audio_info:
                    if audio_in is not None:
                        audio_in.add_info(raw, t_ns)
                elif topic in image_times:
                    camera_message(conn, t_ns, raw)
                elif topic == roles.wrench and wrench is not None:
                    wrench.add(raw, t_ns)
            except KeyError as err:
                raise BagError(f"cannot decode {topic} ({conn.msgtype}): unknown type {err}",
                               path=path) from err
        wrench_arrays = None
        if wrench is not None and len(wrench):
            try:
                wrench_arrays = wrench.arrays()
            except KeyError as err:
                raise BagError(f"cannot decode {roles.wrench} ({topic_types[roles.wrench]}): "
                               f"unknown type {err}", path=path) from err

        warnings += cameras.warnings(path)
        if not counts and reader.message_count and wanted:
            raise BagError(f"the bag's index lists {reader.message_count} messages but none "
                           "could be read (metadata and storage disagree?)", path=path)

        if audio is not None and options.audio_rate and audio.info_format is not None and (
                options.audio_rate != audio.info_format.sample_rate):
            said = ("AudioInfo says" if audio.info_format.source == "AudioInfo"
                    else "audio messages say")
            warnings.append(f"--audio-rate {options.audio_rate} ignored: the bag's {said} "
                            f"{audio.info_format.sample_rate} Hz")
        if audio is not None:
            audio.settle()  # a stream shorter than the check's span: check it now
        if audio is not None and audio_sink is not None:
            flush_audio()  # everything still pending, now with whatever format we have
        audio_stream = audio.finish() if audio is not None else None
        if audio_stream is not None:
            warnings += audio_stream.warnings
        elif roles.audio is None:
            warnings.append(f"{path}: no audio topic (of audio_common, sounddevice_ros, "
                            "foxglove RawAudio or naoqi AudioBuffer; or name one with "
                            "--audio-topic); showing the other streams")

        primary = np.asarray(image_times.get(roles.image, []) if roles.image else [], np.int64)
        order = np.argsort(primary, kind="stable")
        primary = primary[order]
        period_s = float(np.median(np.diff(primary)) / NS_PER_S) if primary.size > 1 else 0.0
        wrench_stream = None
        wrench_recv: Sequence[int] | npt.NDArray[np.int64] = ()
        wrench_hdr: Sequence[int] | npt.NDArray[np.int64] = ()
        if wrench_arrays is not None:
            assert roles.wrench is not None
            t_arr, stamps, v_arr = wrench_arrays
            if stamps is not None:
                first = int(stamps[0])
                anchored = on_bag_clock(roles.wrench, f"force {roles.wrench}", int(t_arr[0]),
                                        first)
                assert anchored is not None
                stamps = stamps + (anchored - first)
                wrench_recv, wrench_hdr = t_arr, stamps
                if use_header:
                    t_arr = stamps
        for kind, recv, hdr, period in (
            (f"camera {roles.image}", image_recv, image_hdr, period_s),
            (f"force {roles.wrench}", wrench_recv, wrench_hdr, period_s),
        ):
            note = _drift_warning(kind, recv, hdr, period)
            if note:
                warnings.append(note)

        if wrench_arrays is not None:
            # Writable arrays over the collected buffers (no copies when already in order).
            if np.any(t_arr[1:] < t_arr[:-1]):
                idx = np.argsort(t_arr, kind="stable")
                t_arr, v_arr = t_arr[idx], v_arr[idx]
            wrench_stream = WrenchStream(t_ns=t_arr, values=v_arr, topic=roles.wrench or "")

        topics = []
        for conn in connections:
            count = counts.get(conn.topic, conn.msgcount)
            span = (last_seen[conn.topic] - first_seen[conn.topic]) / NS_PER_S if (
                conn.topic in first_seen) else (end_ns - start_ns) / NS_PER_S
            rate = (count - 1) / span if count > 1 and span > 0 else 0.0
            topics.append(TopicStats(conn.topic, conn.msgtype, count, rate))

        return BagData(
            path=Path(path),
            start_ns=start_ns,
            end_ns=end_ns,
            audio=audio_stream,
            wrench=wrench_stream,
            image_times_ns=primary,
            image_topic=roles.image,
            topics=topics,
            roles=roles,
            warnings=warnings,
        )


def _intact_messages(reader: Any, connections: Sequence[Any],
                     damaged: Callable[[Exception], None],
                     columns: Mapping[int, ColumnSink] | None = None,
                     ) -> Iterator[tuple[Any, int, bytes]]:
    """``reader.messages(connections=...)`` up to a damaged chunk, which is told to
    ``damaged`` and ends them: the storage readers' own errors (ROS 1 and ROS 2 have no
    common base), or the decompressor's (lz4: RuntimeError, bz2: OSError, zstd: ValueError).

    A ROS 1 bag's are read a chunk at a time (``bag.ros1_messages``), and those of the
    connections in ``columns`` handed to their sinks a chunk at a time instead of yielded;
    another bag's are all yielded (rosbags' ``messages``)."""
    from rosbags.rosbag1 import ReaderError as Ros1ReaderError
    from rosbags.rosbag2 import ReaderError as Ros2ReaderError

    readers: Sequence[Any] = getattr(reader, "readers", ())
    if len(readers) == 1 and ros1_messages.can_read(readers[0]):
        messages = ros1_messages.messages(readers[0], connections, columns)
    else:
        messages = reader.messages(connections=connections)
    while True:
        try:
            message = next(messages)
        except StopIteration:
            return
        except (Ros1ReaderError, Ros2ReaderError, RuntimeError, OSError, ValueError) as err:
            damaged(err)
            return
        yield message


def clock_anchor(t_ns: int, stamp_ns: int) -> int:
    """What a topic's header stamps are moved by onto the bag clock, from its first message
    (receive time ``t_ns``, stamp ``stamp_ns``): nothing when the stamp is within
    :data:`FOREIGN_CLOCK_S` of the receive time, else their difference (ns)."""
    offset = t_ns - stamp_ns
    return offset if abs(offset) > FOREIGN_CLOCK_S * NS_PER_S else 0


@dataclass
class FramesRead:
    """What :func:`read_frames` did: frames handed to the sink, and what it noticed."""

    count: int = 0
    warnings: list[str] = field(default_factory=list)


def read_frames(path: Path, roles: StreamRoles, options: ReadOptions | None,
                frame_sink: FrameSink, *, should_stop: Callable[[], bool] | None = None
                ) -> FramesRead:
    """A pass over the camera topics only (``roles.cameras``, as :func:`read_bag` chose
    them), handing every frame to ``frame_sink`` at the time :func:`read_bag` gives it
    (``options.clock``): for a command that opens its session from a pass without frames
    and logs them after (``tune``). ``should_stop``: asked before each frame (before each
    chunk's, where a ROS 1 chunk's are handed over at once, as :func:`read_bag` does); True
    ends the pass there.

    Raises:
        BagError: the bag cannot be opened.
    """
    options = options or ReadOptions()
    use_header = options.clock == "header"
    out = FramesRead()
    with open_bag(Path(path)) as opened:
        reader: Any = opened.reader
        wanted = [c for c in reader.connections if c.topic in set(roles.cameras)]
        cameras = CameraReader(reader.typestore.fielddefs, bool(reader.is2),
                                reader.deserialize)
        anchors: dict[str, int] = {}

        def damaged(err: Exception) -> None:
            out.warnings.append(f"{path}: stopped reading frames at a damaged chunk ({err})")

        def one(conn: Any, t_ns: int, raw: bytes) -> None:
            msg = cameras.message(raw, conn.msgtype)
            frame_ns = t_ns
            stamp = stamp_ns(msg)
            if use_header and stamp is not None:
                anchor = anchors.setdefault(conn.topic, clock_anchor(t_ns, stamp))
                frame_ns = stamp + anchor
            frame = cameras.frame(msg, conn.msgtype, frame_ns, conn.topic)
            if frame is not None:
                frame_sink(frame)
                out.count += 1

        def block(conn: Any, column: MessageColumn) -> None:
            if should_stop is not None and should_stop():
                raise _Stopped
            frames = cameras.column(column, conn.msgtype)
            if frames is None:
                for t_ns, raw in column.messages():
                    one(conn, t_ns, raw)
                return
            frame_ns = column.times
            if use_header:
                anchor = anchors.setdefault(conn.topic, clock_anchor(
                    int(column.times[0]), int(frames.stamps_ns[0])))
                frame_ns = frames.stamps_ns + anchor
            hand_over(frame_sink, EncodedFrames(conn.topic, MessageColumn(
                column.buffer, frames.spans, frame_ns), frames.media_type))
            out.count += len(frame_ns)

        columns: dict[int, ColumnSink] = {c.id: block for c in wanted
                                          if c.msgtype.endswith("CompressedImage")}
        try:
            for conn, t_ns, raw in _intact_messages(reader, wanted, damaged, columns):
                if should_stop is not None and should_stop():
                    break
                one(conn, t_ns, raw)
        except _Stopped:
            pass
        out.warnings += cameras.warnings(path)
    return out


class _Stopped(Exception):  # noqa: N818 - an internal signal, not an error users see
    """``read_frames``' ``should_stop`` said stop inside a chunk's frames."""

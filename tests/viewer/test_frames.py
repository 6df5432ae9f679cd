"""viewer.frames: camera frames logged in column batches, read back from real .rrd files."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from counting_recording import CountingFlushes
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.bag.ros1_messages import MessageColumn
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import EncodedFrames, ImageFrame
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.frames import FrameLogger, blob_array

START_NS = 1_700_000_000 * NS_PER_S


@pytest.mark.parametrize("encoding", ["rgb8", "jpeg"])
def test_frames_are_let_go_once_logged(make_bag: Callable[..., BagTruth], tmp_path: Path,
                                       encoding: str) -> None:
    """However many frames the bag has, at most the logger's bounded queue of them is alive
    at any time (raw ones wait for their JPEG, encoded ones are passed on as bytes)."""
    truth = make_bag(duration_s=12.0, fps=30.0, image_encoding=encoding,
                     contacts=((2.0, 3.0),))
    rec = rr.RecordingStream(paths.APP_ID, recording_id=f"frames-{encoding}")
    out = tmp_path / "frames.rrd"
    rec.save(str(out))
    logger = FrameLogger(rec, raw=False)
    seen: list[weakref.ref[ImageFrame]] = []
    most_alive = 0

    def sink(frame: ImageFrame) -> None:
        nonlocal most_alive
        seen.append(weakref.ref(frame))
        logger(frame)
        most_alive = max(most_alive, sum(r() is not None for r in seen[-200:]))

    data = read_bag(truth.path, frame_sink=sink, start_sink=lambda ns: setattr(
        logger, "start_ns", ns))
    logger.close()
    rec.flush()
    rec.disconnect()
    n = truth.image_times_ns.size
    assert n >= 300 and len(seen) == n == data.image_times_ns.size
    assert most_alive <= logger._max_pending + 1 < n // 4, (most_alive, logger._max_pending)
    assert sum(r() is not None for r in seen) == 0, "frames still held after the pass"
    rows = sum(c.to_record_batch().num_rows for c in RrdReader(out).stream().filter(
        content=paths.camera(truth.image_topic or "")).to_chunks() if not c.is_static)
    assert rows == n


@pytest.mark.parametrize(("encoding", "raw"), [("jpeg", False), ("rgb8", True)])
def test_the_recording_is_flushed_every_flush_bytes_of_frames(
        make_bag: Callable[..., BagTruth], tmp_path: Path, encoding: str, raw: bool) -> None:
    """Rerun's sinks queue without a bound: the logger flushes after each ``flush_bytes`` of
    frames sent (JPEGs passed through in column batches; raw frames logged one by one), and
    every frame still reaches the file."""
    truth = make_bag(duration_s=4.0, fps=30.0, image_encoding=encoding, contacts=((1.0, 2.0),))
    out = tmp_path / "flushed.rrd"
    rec = CountingFlushes(paths.APP_ID, recording_id=f"flush-{encoding}")
    rec.save(str(out))
    sizes: list[int] = []
    logger: FrameLogger | None = None

    def sink(frame: ImageFrame) -> None:
        assert logger is not None
        sizes.append(len(frame.encoded) if frame.encoded is not None
                     else int(frame.pixels.nbytes if frame.pixels is not None else 0))
        logger(frame)

    logger = FrameLogger(rec, raw=raw, passthrough_batch=7, flush_bytes=1)
    read_bag(truth.path, frame_sink=sink, start_sink=lambda ns: setattr(logger, "start_ns", ns))
    logger.close()
    total, every_send = sum(sizes), rec.flushes
    n = len(sizes)
    assert n >= 100 and total > 0
    # flush_bytes=1: one flush a send (a batch of 7 passed through, or each raw frame)
    assert every_send == (n if raw else -(-n // 7)), (every_send, n)
    rec.disconnect()

    rec = CountingFlushes(paths.APP_ID, recording_id=f"flush-{encoding}-2")
    rec.save(str(out))
    sizes.clear()
    flush_bytes = total // 5
    logger = FrameLogger(rec, raw=raw, passthrough_batch=7, flush_bytes=flush_bytes)
    read_bag(truth.path, frame_sink=sink, start_sink=lambda ns: setattr(logger, "start_ns", ns))
    logger.close()
    assert sum(sizes) == total
    # each flush after at least flush_bytes more, and at most one send's bytes past it
    assert 4 <= rec.flushes <= 5, rec.flushes
    rec.flush()
    rec.disconnect()
    rows = sum(c.to_record_batch().num_rows for c in RrdReader(out).stream().filter(
        content=paths.camera(truth.image_topic or "")).to_chunks() if not c.is_static)
    assert rows == n


def test_the_blob_column_is_rerun_s_own_conversion() -> None:
    """``blob_array`` builds the column Rerun builds from a list of byte strings (its own
    conversion, the oracle): several frames, an empty one among them, and a single blob
    given as a numpy array (the clip's WAV)."""
    frames = [b"\xff\xd8abc", b"", bytes(range(256)) * 3, b"z"]
    assert blob_array(frames).equals(rr.components.BlobBatch(frames).as_arrow_array())
    wav = np.frombuffer(b"RIFF....WAVEdata", np.uint8)
    one = blob_array([wav])
    assert one.equals(rr.components.BlobBatch([wav.tobytes()]).as_arrow_array())
    assert one.values.to_numpy().ctypes.data == wav.ctypes.data  # no copy of one blob


def _camera_rows(rrd: Path, topic: str) -> list[tuple[int, bytes, str]]:
    """(bag time ns, blob bytes, media type) of each camera row in the file, in time order."""
    rows = []
    for chunk in RrdReader(rrd).stream().filter(content=paths.camera(topic)).to_chunks():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        times = batch.column(paths.TIMELINE).cast("int64").to_pylist()
        blobs = batch.column("EncodedImage:blob").to_pylist()
        media = batch.column("EncodedImage:media_type").to_pylist()
        rows += [(t, bytes(b[0]), m[0]) for t, b, m in zip(times, blobs, media, strict=True)]
    return sorted(rows)


def _chunk(pictures: list[bytes], first_ns: int, topic: str = "/cam"
           ) -> tuple[EncodedFrames, bytearray]:
    """The pictures as a chunk holds them: other bytes before and between them."""
    buffer, spans = bytearray(b"record header"), []
    for k, picture in enumerate(pictures):
        buffer += bytes(7 + k % 5)  # the next record's and message's headers
        spans.append((len(buffer), len(buffer) + len(picture)))
        buffer += picture
    t_ns = first_ns + np.arange(len(pictures), dtype=np.int64) * 33_333_333
    pictures = MessageColumn(buffer, np.array(spans, np.int64), t_ns)
    return EncodedFrames(topic, pictures, "image/jpeg"), buffer


def test_a_chunk_s_frames_reach_the_file_as_given(tmp_path: Path) -> None:
    """Frames given a chunk at a time (their buffer overwritten as soon as the call
    returns, as the bag reader reuses it), between frames given one at a time: each row in
    the file is its frame's bytes at its time."""
    rng = np.random.default_rng(3)
    rec = rr.RecordingStream(paths.APP_ID, recording_id="chunks")
    out = tmp_path / "chunks.rrd"
    rec.save(str(out))
    logger = FrameLogger(rec, START_NS, passthrough_batch=7)
    expected: list[tuple[int, bytes, str]] = []
    t_ns = START_NS
    for n in (3, 10, 1, 20, 0, 6):
        pictures = [b"\xff\xd8" + rng.bytes(int(rng.integers(0, 900))) for _ in range(n)]
        frames, buffer = _chunk(pictures, t_ns)
        logger.add_encoded(frames)
        buffer[:] = bytes(len(buffer))  # the reader's next chunk
        expected += [(int(t), p, "image/jpeg") for t, p in zip(frames.pictures.times, pictures,
                                                              strict=True)]
        t_ns += 40 * 33_333_333
        one = b"\xff\xd8one" + bytes(n)
        logger(ImageFrame(t_ns, "/cam", encoded=one, media_type="image/jpeg"))
        expected.append((t_ns, one, "image/jpeg"))
        t_ns += 33_333_333
    logger.close()
    rec.flush()
    rec.disconnect()
    assert logger.count == len(expected) == 46
    assert _camera_rows(out, "/cam") == sorted(expected)


def _sends(rrd: Path, topic: str) -> list[int]:
    """Rows of each camera chunk in the file (one ``send_columns`` each), in time order."""
    chunks = [c.to_record_batch() for c in RrdReader(rrd).stream().filter(
        content=paths.camera(topic)).to_chunks() if not c.is_static]
    first = [b.column(paths.TIMELINE).cast("int64")[0].as_py() for b in chunks]
    return [b.num_rows for _, b in sorted(zip(first, chunks, strict=True),
                                          key=lambda pair: pair[0])]


def test_chunks_are_sent_together_up_to_a_batch_and_flushed(tmp_path: Path) -> None:
    """Chunks of 3 frames with ``passthrough_batch`` 7: sent 9 at a time (a chunk is never
    split), the rest at close; with ``flush_bytes`` 1, a flush after each send. A chunk past
    ``passthrough_bytes`` is sent at once."""
    for name, batch, limit, sizes in (("small", 7, 8 << 20, [3] * 10),
                                      ("large", 60, 1000, [5, 1])):
        rec = CountingFlushes(paths.APP_ID, recording_id=name)
        out = tmp_path / f"{name}.rrd"
        rec.save(str(out))
        logger = FrameLogger(rec, START_NS, passthrough_batch=batch, passthrough_bytes=limit,
                             flush_bytes=1)
        t_ns = START_NS
        for n in sizes:
            frames, _ = _chunk([b"\xff\xd8" + bytes([k]) * 600 for k in range(n)], t_ns)
            logger.add_encoded(frames)
            t_ns += n * 33_333_333
        logger.close()
        flushes = rec.flushes
        rec.flush()
        rec.disconnect()
        expected = [9, 9, 9, 3] if name == "small" else [5, 1]
        assert _sends(out, "/cam") == expected
        assert flushes == len(expected)

"""Camera frames into a Rerun recording, in column batches, never all held.

:class:`FrameLogger` takes the frames in bag order: one :class:`ImageFrame` at a time, or a
chunk's compressed frames at once (:class:`EncodedFrames`, ``streams.read``'s column path),
whose bytes are copied once, straight into the batch being filled. Raw frames are
JPEG-compressed on worker threads, a bounded number at a time, so memory stays flat however
long the bag is.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

from blueprints import paths
from contact_viewer.streams.frames import frame_jpeg
from contact_viewer.streams.types import EncodedFrames, ImageFrame
from contact_viewer.viewer.flushing import Flusher
from contact_viewer.viewer.timelines import set_time, timestamps

__all__ = ["FrameLogger", "blob_array", "blob_column"]


class FrameLogger:
    """Receives camera frames in bag order and logs them in column batches (one frame at a
    time, or a chunk's compressed frames at once: :meth:`add_encoded`).

    Frames the bag holds compressed are passed through (no re-encode) and sent
    ``passthrough_batch`` frames or ``passthrough_bytes`` at a time, whichever comes first
    (Rerun's cost per ``send_columns`` call is as large as a few frames' bytes, so 15-frame
    batches of JPEGs spent about twice the CPU of 60-frame ones). Raw frames are compressed on
    worker threads and sent ``batch`` at a time, at most ``batch * (workers + 2)`` of them
    waiting (a raw 640x480 frame is 0.9 MB). Nothing else of a frame is kept.

    The recording is flushed after every ``flush_bytes`` of frames sent: Rerun's sinks queue
    without a bound, and the bag is read faster than a file sink writes (or a viewer takes)
    a long take's frames, so without it the queue grew with the take (`view --save` of a
    60-min JPEG bag peaked at 842-1352 MiB while reading, at 666-668 MiB with a flush every
    128 MiB, in about the same time).

    Args:
        rec: the recording.
        start_ns: the bag's start (ns), the zero of the ``bag_seconds`` timeline; None until the
            reader says it (set :attr:`start_ns` before the first frame).
        raw: log decoded frames uncompressed (``--raw-images``; ~20x larger recordings).
        jpeg_quality: quality of the JPEG made from raw frames.
        batch: raw frames per ``send_columns`` call.
        workers: compression threads.
        passthrough_batch: compressed frames per ``send_columns`` call at most.
        passthrough_bytes: their bytes per call at most.
        flush_bytes: frame bytes sent between two flushes of the recording.
    """

    def __init__(self, rec: rr.RecordingStream, start_ns: int | None = None, *,
                 raw: bool = False, jpeg_quality: int = 85, batch: int = 15,
                 workers: int = 2, passthrough_batch: int = 60,
                 passthrough_bytes: int = 8 << 20, flush_bytes: int = 128 << 20) -> None:
        self.rec = rec
        self.start_ns = start_ns
        self.raw = raw
        self.quality = jpeg_quality
        self.batch = batch
        self.passthrough_batch = passthrough_batch
        self.passthrough_bytes = passthrough_bytes
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="cv-jpeg")
        # (entity, t_ns, bytes or the future of (bytes, media type), media type) in bag order.
        self._pending: deque[tuple[str, int, bytes | Future[tuple[bytes, str]], str]] = deque()
        self._max_pending = batch * (workers + 2)
        self._compressing = 0  # futures among the pending
        self._pending_bytes = 0  # bytes of the passed-through pending
        self._flusher = Flusher(rec, flush_bytes)
        # Per entity, the compressed frames given by add_encoded, not sent yet.
        self._batches: dict[str, _Batch] = {}
        self.count = 0

    def _start(self) -> int:
        if self.start_ns is None:
            raise RuntimeError("FrameLogger.start_ns must be set before the first frame")
        return self.start_ns

    def __call__(self, frame: ImageFrame) -> None:
        if self._batches:
            self._send_batches()  # keep bag order on the entity
        self.count += 1
        entity = paths.camera(frame.topic)
        if frame.encoded is not None:
            self._pending.append((entity, frame.t_ns, frame.encoded,
                                  frame.media_type or "image/jpeg"))
            self._pending_bytes += len(frame.encoded)
            if (len(self._pending) >= self.passthrough_batch
                    or self._pending_bytes >= self.passthrough_bytes):
                self._send(len(self._pending))
            return
        if frame.color_model == "depth" or self.raw:
            self._send(len(self._pending))  # keep bag order on the entity
            set_time(self.rec, frame.t_ns, self._start())
            assert frame.pixels is not None
            if frame.color_model == "depth":
                self.rec.log(entity, rr.DepthImage(frame.pixels, meter=1000.0))  # type: ignore[arg-type]
            else:
                self.rec.log(entity, rr.Image(frame.pixels, color_model=frame.color_model))  # type: ignore[arg-type]
            self._sent(frame.pixels.nbytes)
            return
        self._pending.append((entity, frame.t_ns, self._pool.submit(self._compress, frame),
                              "image/jpeg"))
        self._compressing += 1
        if self._compressing >= self._max_pending:
            # every whole batch, oldest first, waiting on the futures in order
            whole = len(self._pending) - len(self._pending) % self.batch
            for _ in range(whole // self.batch):
                self._send(self.batch)

    def add_encoded(self, frames: EncodedFrames) -> None:
        """Several compressed frames of one camera at once (a chunk's; ``streams.read``):
        their bytes copied into the entity's batch, sent as :meth:`__call__`'s are, at
        ``passthrough_batch`` frames or ``passthrough_bytes``."""
        if not len(frames):
            return
        if self._pending:
            self._send(len(self._pending))  # keep bag order on the entity
        self.count += len(frames)
        entity = paths.camera(frames.topic)
        nbytes = int(frames.pictures.sizes.sum())
        batch = self._batches.get(entity)
        if batch is not None and not batch.fits(nbytes):
            self._send_batch(entity)
            batch = None
        if batch is None:
            batch = self._batches[entity] = _Batch(max(self.passthrough_bytes, nbytes))
        batch.add(frames)
        if len(batch) >= self.passthrough_batch or batch.used >= self.passthrough_bytes:
            self._send_batch(entity)

    def _send_batch(self, entity: str) -> None:
        batch = self._batches.pop(entity)
        if not len(batch):
            return
        self._log(entity, np.concatenate(batch.times),
                  blob_column(batch.buffer[:batch.used], np.concatenate(batch.sizes)),
                  batch.media, batch.used)

    def _send_batches(self) -> None:
        for entity in list(self._batches):
            self._send_batch(entity)

    def _compress(self, frame: ImageFrame) -> tuple[bytes, str]:
        return frame_jpeg(frame, self.quality), "image/jpeg"

    def _send(self, count: int) -> None:
        """Send the oldest ``count`` pending frames (bag order is kept)."""
        group: dict[str, tuple[list[int], list[bytes], list[str]]] = {}
        for _ in range(min(count, len(self._pending))):
            entity, t_ns, item, media = self._pending.popleft()
            if isinstance(item, Future):
                blob, media = item.result()
                self._compressing -= 1
            else:
                blob = item
                self._pending_bytes -= len(blob)
            times, blobs, medias = group.setdefault(entity, ([], [], []))
            times.append(t_ns)
            blobs.append(blob)
            medias.append(media)
        for entity, (times, blobs, medias) in group.items():
            self._log(entity, times, blob_array(blobs), medias, sum(len(b) for b in blobs))

    def _log(self, entity: str, times: Sequence[int] | npt.NDArray[np.int64], blobs: pa.Array,
             medias: list[str], nbytes: int) -> None:
        """One column batch of compressed frames (``blobs``: Rerun's blob column), then
        :meth:`_sent` of their ``nbytes``."""
        self.rec.send_columns(entity, indexes=timestamps(times, self._start()),
                              columns=rr.EncodedImage.columns(blob=blobs, media_type=medias))
        self._sent(nbytes)

    def _sent(self, nbytes: int) -> None:
        """Count ``nbytes`` of frames sent; flush once ``flush_bytes`` are (the flush waits
        until the sink has taken them)."""
        self._flusher.sent(nbytes)

    def close(self) -> None:
        """Log what is still pending and stop the workers."""
        self._send(len(self._pending))
        self._send_batches()
        self._pool.shutdown(wait=True)


class _Batch:
    """One entity's compressed frames waiting to be sent, their bytes in one buffer."""

    def __init__(self, capacity: int) -> None:
        self.buffer = np.empty(capacity, np.uint8)
        self.used = 0
        self.sizes: list[npt.NDArray[np.int64]] = []
        self.times: list[npt.NDArray[np.int64]] = []
        self.media: list[str] = []

    def fits(self, nbytes: int) -> bool:
        return self.used + nbytes <= self.buffer.size

    def add(self, frames: EncodedFrames) -> None:
        pictures = frames.pictures
        src = np.frombuffer(pictures.buffer, np.uint8)
        sizes = pictures.sizes
        total = int(sizes.sum())
        np.concatenate([src[s:e] for s, e in pictures.spans.tolist()],
                       out=self.buffer[self.used:self.used + total])
        self.used += total
        self.sizes.append(sizes)
        self.times.append(pictures.times)
        self.media += [frames.media_type] * len(frames)

    def __len__(self) -> int:
        return len(self.media)


def blob_column(joined: npt.NDArray[np.uint8], sizes: npt.NDArray[np.int64]) -> pa.Array:
    """Rerun's blob column (one blob a row) of blobs of ``sizes`` bytes held one after the
    other in ``joined`` (no copy of them)."""
    offsets = np.zeros(sizes.size + 1, np.int32)
    np.cumsum(sizes, out=offsets[1:])
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(joined),
                                    type=rr.components.BlobBatch._ARROW_DATATYPE)


def blob_array(blobs: Sequence[bytes | npt.NDArray[np.uint8]]) -> pa.Array:
    """Rerun's blob column (one blob a row) of these byte strings, built at once: their bytes
    joined in one buffer (a single blob's: no copy) and their offsets. Rerun's own conversion
    of a list makes an Arrow array of each blob in Python first (about 8 % of ``view
    --save``'s main thread on a JPEG take)."""
    lengths = np.fromiter((len(b) for b in blobs), np.int64, len(blobs))
    views = [np.frombuffer(b, np.uint8) for b in blobs]
    return blob_column(views[0] if len(views) == 1 else np.concatenate(views), lengths)

"""The spectrogram panels: the whole bag's mel spectrogram and a 2 s window that follows the
time cursor, each with frequency labels and a line at the cursor.

Both come from the mel spectrogram in dB, relative to its loudest bin (``signals.spectrogram``:
``power_to_db``). :func:`log_mel` logs a :class:`MelSpectrogram` already computed;
:func:`log_mel_stream` computes it from the audio in blocks: the first pass finds the loudest
bin (the dB reference), then each block is converted, the cursor windows it completes logged
and the whole-bag image's columns averaged. Past :data:`MEL_CACHE_BYTES` of columns (a long
bag: 44 KB a second of audio as float32) the first pass's are set aside in a temporary file
(``fsio.large_temp_folder``, removed once read back; 125 MB for an hour of 22.05 kHz audio)
instead of being held, and read back, bit for bit, by the second pass; where that file
cannot be written they are computed again from where it failed. So the whole spectrogram is
never held. The two log the same values.
"""

from __future__ import annotations

import copy
import io
import itertools
import queue
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import cast

import numpy as np
import numpy.typing as npt
import rerun as rr
from rerun.encodings import ChannelDatatype
from threadpoolctl import threadpool_limits

from blueprints import paths
from contact_viewer.fsio import large_temp_folder
from contact_viewer.session.timebase import Timebase
from contact_viewer.signals.spectrogram import (
    BLOCK_FRAMES,
    MelSpectrogram,
    MelStream,
    hz_to_mel,
    stft_frames,
    to_uint8,
)
from contact_viewer.viewer.flushing import Flusher
from contact_viewer.viewer.timelines import timestamps

MEL_LIVE_RATE_HZ = 5.0
MEL_LIVE_BATCH = 300
MEL_LIVE_WINDOW_S = 2.0
#: Columns of the whole-bag spectrogram, whatever the bag's length: 8:1 with 128 mel rows,
#: about the aspect of its panel.
MEL_FULL_COLUMNS = 1024
#: Frequencies labelled beside the spectrograms' rows, Hz (those below sr / 2).
MEL_AXIS_HZ = (500, 1000, 2000, 4000, 8000, 16000)
#: The whole-bag spectrogram's time cursor is logged this often, per second of bag.
MEL_CURSOR_RATE_HZ = 10.0
#: The dB range kept below the loudest bin (``power_to_db``'s ``top_db``).
TOP_DB = 80.0
#: :func:`log_mel_stream` keeps the columns of its first pass in memory up to this size
#: (about 12 min of 22.05 kHz audio at 128 mels); those after it are set aside in a
#: temporary file. 64 MiB held the 60-min view's peak RSS about 20 MiB higher.
MEL_CACHE_BYTES = 32 << 20
_AMIN = 1e-10

AXIS_COLOR = (200, 200, 200)
CURSOR_COLOR = (0, 200, 255)


def log_mel(rec: rr.RecordingStream, mel: MelSpectrogram, tb: Timebase, *,
            live: bool = True) -> None:
    """The whole-bag spectrogram (static) and a 2 s window that follows the time cursor, each
    with frequency labels beside its rows and a line at the time cursor.

    The cursor window is logged ``MEL_LIVE_RATE_HZ`` times a second (22 KB each for 128 mels),
    in batches, so an hour of audio costs ~400 MB of recording and never that much memory;
    the whole-bag one's cursor line ``MEL_CURSOR_RATE_HZ`` times a second. ``live`` False
    leaves the cursor window out (a live viewer whose layout does not show it).
    """
    _log_columns(rec, iter([mel.db]), mel.n_frames, mel.db.shape[0], mel.hop_s,
                 float(mel.sample_rate), tb, live=live)


def log_mel_stream(rec: rr.RecordingStream,
                   blocks: Callable[[], Iterable[npt.NDArray[np.floating]]], n_samples: int,
                   sample_rate: float, tb: Timebase, *, n_mels: int = 128, n_fft: int = 1024,
                   hop_length: int = 256, block_frames: int = BLOCK_FRAMES,
                   cache_bytes: int = MEL_CACHE_BYTES,
                   first_pass: MelFirstPass | None = None, live: bool = True) -> None:
    """:func:`log_mel` of ``mel_spectrogram_blocks(blocks(), sample_rate)`` (the same
    values; ``block_frames`` as there), the mono signal given as consecutive blocks
    (``blocks()``: called again for a second pass; ``n_samples`` in all).

    The first pass finds the loudest bin (the dB reference) and keeps the columns in dB while
    they take at most ``cache_bytes``; the columns past that are computed again by a second
    pass that starts where the cache filled (the stream's state there is kept), so a long
    bag's whole spectrogram is never held and its first ``cache_bytes`` are computed once.
    ``first_pass``: that pass, already made over the same samples (``MelBackground``, while
    the bag was read); used when it covers ``n_samples`` with these settings. ``live``: as
    :func:`log_mel`'s.

    The mel filters' products run on one BLAS thread: OpenBLAS's other threads, woken for
    each batch's product (~10 ms), spin between batches and took ~17 % of ``view --save``'s
    CPU on 2 cores (the 900 s bag: 7.6 -> 5.9 s) for no gain in time.
    """
    settings = (float(sample_rate), n_mels, n_fft, hop_length, block_frames, cache_bytes)
    with threadpool_limits(limits=1, user_api="blas"):
        if (first_pass is None or not first_pass.done or first_pass.settings != settings
                or first_pass.n_samples != n_samples):
            first_pass = MelFirstPass(sample_rate, n_mels=n_mels, n_fft=n_fft,
                                      hop_length=hop_length, block_frames=block_frames,
                                      cache_bytes=cache_bytes)
            for block in blocks():
                first_pass.push(block)
            first_pass.finish()
        _log_mel_stream(rec, blocks, n_samples, sample_rate, tb, first_pass, live=live)


class MelFirstPass:
    """The first pass of :func:`log_mel_stream` over mono blocks pushed in order (any
    lengths): the loudest bin in dB (:attr:`ref`), the columns in dB while they take at most
    ``cache_bytes`` (:attr:`kept`), those after them in a temporary file (:attr:`set_aside`,
    read back by :meth:`read_back`), and, when that file could not be written, where that
    happened (:attr:`resume`: the index of the first sample of the block whose columns were
    neither kept nor set aside, and the stream as it was before that block), else None.

    Args: as :func:`log_mel_stream`'s (``sample_rate`` in Hz; sizes in samples and frames).
    """

    def __init__(self, sample_rate: float, *, n_mels: int = 128, n_fft: int = 1024,
                 hop_length: int = 256, block_frames: int = BLOCK_FRAMES,
                 cache_bytes: int = MEL_CACHE_BYTES) -> None:
        self.settings = (float(sample_rate), n_mels, n_fft, hop_length, block_frames,
                         cache_bytes)
        self.stream = MelStream(sample_rate, n_mels=n_mels, n_fft=n_fft,
                                hop_length=hop_length, block_frames=block_frames)
        self.cache_bytes = cache_bytes
        self.ref = np.float32(10.0 * np.log10(_AMIN))  # power_to_db's reference
        self.kept: list[npt.NDArray[np.float32]] = []  # in order
        self.held = 0  # bytes of ``kept``
        self.set_aside: list[tuple[int, ...]] = []  # shapes of the blocks in the file
        self._file: io.RawIOBase | None = None
        self.resume: tuple[int, MelStream] | None = None
        self.n_samples = 0
        self.done = False

    def push(self, block: npt.NDArray[np.floating]) -> None:
        """The next mono samples, shape (k,)."""
        before = copy.copy(self.stream)  # push and finish replace its pieces, never change them
        self._add(self.stream.push(block), before)
        self.n_samples += int(np.size(block))

    def finish(self) -> None:
        """The last columns (into the trailing zero padding)."""
        before = copy.copy(self.stream)
        self._add(self.stream.finish(), before)
        self.done = True

    def _add(self, power: npt.NDArray[np.float32], before: MelStream) -> None:
        db = _log_power(power)
        if db.size:
            self.ref = max(self.ref, db.max())
        if self.resume is not None:
            return  # computed again from there
        if not self.set_aside and self.held + db.nbytes <= self.cache_bytes:
            self.kept.append(db)
            self.held += db.nbytes
        elif not self._write(db):
            self.resume = (self.n_samples, before)

    def _write(self, db: npt.NDArray[np.float32]) -> bool:
        """Set ``db`` aside in the file; False when it cannot be written there."""
        try:
            if self._file is None:
                # unbuffered: a write that fails leaves nothing half-written to flush later;
                # open across pushes, closed by close() (or read_back)
                self._file = cast(io.RawIOBase, tempfile.TemporaryFile(  # noqa: SIM115
                    prefix="cv-mel-", dir=large_temp_folder(), buffering=0))
            np.ascontiguousarray(db, np.float32).tofile(self._file)
        except OSError:
            return False
        self.set_aside.append(db.shape)
        return True

    def read_back(self) -> Iterator[npt.NDArray[np.float32]]:
        """The blocks set aside, in order, as they were written (then the file is closed)."""
        if self._file is None:
            return
        try:
            self._file.seek(0)
            for shape in self.set_aside:
                count = int(np.prod(shape))
                block = np.fromfile(self._file, np.float32, count)
                if block.size != count:
                    raise OSError("the mel's columns set aside ended early")
                yield block.reshape(shape)
        finally:
            self.close()

    def close(self) -> None:
        """Remove the file of the blocks set aside (nothing read back after)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        self.set_aside = []


class MelBackground:
    """:class:`MelFirstPass` on a thread of its own, fed while a bag is read.

    The reading thread spends its time in Python (rosbags, one message at a time); the
    pass's FFTs and products run in numpy and BLAS without the GIL, so on a second core they
    cost the reading next to nothing (the 900 s bag: ~1.2 s of ``view --save`` otherwise,
    after the reading). At most ``queue_blocks`` blocks wait (the reading waits beyond).

    ``push`` hands the mono block that starts at sample ``first_index``; a gap, a change of
    rate or a failure in the pass makes :meth:`result` None (the caller computes it again).
    ``block_frames``, ``cache_bytes``: as :func:`log_mel_stream`'s (the other settings are
    its defaults).
    """

    def __init__(self, queue_blocks: int = 8, *, block_frames: int = BLOCK_FRAMES,
                 cache_bytes: int = MEL_CACHE_BYTES) -> None:
        self._settings = {"block_frames": block_frames, "cache_bytes": cache_bytes}
        self._queue: queue.Queue[npt.NDArray[np.float32] | None] = queue.Queue(queue_blocks)
        self._thread: threading.Thread | None = None
        self._pass: MelFirstPass | None = None
        self._rate: float | None = None
        self._next = 0  # the sample index the next block must start at
        self._broken = False
        self._failed: BaseException | None = None

    def push(self, first_index: int, mono: npt.NDArray[np.float32], sample_rate: float) -> None:
        if self._broken:
            return
        if self._thread is None:
            self._rate = float(sample_rate)
            self._pass = MelFirstPass(sample_rate, **self._settings)
            self._thread = threading.Thread(target=self._run, name="cv-mel", daemon=True)
            self._thread.start()
        if first_index != self._next or float(sample_rate) != self._rate:
            self._broken = True
            self._queue.put(None)  # stop the pass: it is not of these samples
            return
        self._next += mono.size
        self._queue.put(mono)

    def _run(self) -> None:
        assert self._pass is not None
        ended = False  # the end of the blocks was taken from the queue
        try:
            with threadpool_limits(limits=1, user_api="blas"):
                while (block := self._queue.get()) is not None:
                    self._pass.push(block)
                ended = True
                if not self._broken:
                    self._pass.finish()
        except Exception as err:  # the caller computes the pass again
            self._failed = err
            while not ended and self._queue.get() is not None:  # let the reader go on
                pass

    def result(self) -> MelFirstPass | None:
        """The finished pass (waiting for it), or None (no audio, a gap, a failure)."""
        if self._thread is None:
            return None
        if not self._broken:
            self._queue.put(None)
        self._thread.join()
        if self._broken or self._failed is not None or self._pass is None:
            return None
        return self._pass


def _log_mel_stream(rec: rr.RecordingStream,
                    blocks: Callable[[], Iterable[npt.NDArray[np.floating]]], n_samples: int,
                    sample_rate: float, tb: Timebase, first: MelFirstPass, *,
                    live: bool = True) -> None:
    _, n_mels, n_fft, hop_length, _, _ = first.settings
    ref, kept, resume = first.ref, first.kept, first.resume
    first.kept = []  # handed on: let go of column by column

    def rest(skip: int, stream: MelStream) -> Iterator[npt.NDArray[np.float32]]:
        """The columns from sample ``skip`` on, ``stream`` as it was there."""
        seen = 0
        for block in blocks():
            start, seen = seen, seen + int(np.size(block))
            if seen > skip:
                yield _log_power(stream.push(block[max(0, skip - start):]))
        yield _log_power(stream.finish())

    def db_blocks() -> Iterator[npt.NDArray[np.float32]]:
        source = itertools.chain(_drain(kept), first.read_back(),
                                 rest(*resume) if resume is not None else ())
        for db in source:
            db -= ref
            yield np.maximum(db, -TOP_DB).astype(np.float32)

    n_frames = stft_frames(n_samples, n_fft=n_fft, hop_length=hop_length)
    _log_columns(rec, db_blocks(), n_frames, n_mels, hop_length / sample_rate, sample_rate, tb,
                 live=live)


def _drain(items: list[npt.NDArray[np.float32]]) -> Iterator[npt.NDArray[np.float32]]:
    """The items in order, each let go of once given."""
    items.reverse()
    while items:
        yield items.pop()


def _log_power(power: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    # power_to_db's first step, on float32 as it is there
    return (10.0 * np.log10(np.maximum(power, _AMIN))).astype(np.float32, copy=False)


def _log_columns(rec: rr.RecordingStream, db_blocks: Iterator[npt.NDArray[np.float32]],
                 n_frames: int, n_mels: int, hop_s: float, sample_rate: float,
                 tb: Timebase, *, live: bool = True) -> None:
    """Both panels from the spectrogram's dB columns, given in order in blocks of any width
    (``n_frames`` in all); ``live`` False: the whole-bag one only."""
    half = round(MEL_LIVE_WINDOW_S / 2 / hop_s)
    height = float(n_mels)
    _log_statics(rec, n_mels, sample_rate, half, height, live=live)
    duration_s = n_frames * hop_s
    cursor_s = np.arange(0.0, duration_s, 1.0 / MEL_CURSOR_RATE_HZ)
    x = cursor_s / duration_s * MEL_FULL_COLUMNS
    strips = np.stack([np.column_stack([x, np.zeros_like(x)]),
                       np.column_stack([x, np.full_like(x, height)])], axis=1)
    # One (n, 2, 2) array (Rerun's numpy path: one conversion), not a list of n strips that
    # Rerun converts one by one (0.18 s of CPU for 15 min of bag): the same Arrow column.
    rec.send_columns(paths.MEL_FULL_CURSOR,
                     indexes=timestamps(tb.audio_s_to_ns(cursor_s), tb.start_ns),
                     columns=rr.LineStrips2D.columns(strips=strips))

    fmt = rr.components.ImageFormat(width=2 * half, height=n_mels,
                                    channel_datatype=ChannelDatatype.U8)
    step = max(1, round(1.0 / MEL_LIVE_RATE_HZ / hop_s))
    centres = np.arange(0, n_frames, step) if live else np.zeros(0, np.int64)
    batches = [b for b in np.array_split(
        centres, max(1, int(np.ceil(centres.size / MEL_LIVE_BATCH)))) if b.size]
    averager = _ColumnAverager(n_frames, n_mels)
    flusher = Flusher(rec)  # an hour's windows are ~400 MB
    # uint8 columns [first, first + span.shape[1]) of the image, 0 (the floor) past its ends
    first, span = -half, np.zeros((n_mels, half), np.uint8)
    done = 0  # frames converted so far
    for db in db_blocks:
        averager.push(db)
        if not live:
            continue
        span = np.concatenate((span, to_uint8(db)), axis=1)
        done += db.shape[1]
        if done >= n_frames:  # the end: black past it
            span = np.concatenate((span, np.zeros((n_mels, half), np.uint8)), axis=1)
        while batches and (done >= n_frames or int(batches[0][-1]) + half <= done):
            batch = batches.pop(0)
            windows = np.stack([span[:, c - half - first:c + half - first].ravel()
                                for c in batch])
            rec.send_columns(paths.MEL_LIVE,
                             indexes=timestamps(tb.audio_s_to_ns(batch * hop_s), tb.start_ns),
                             columns=rr.DepthImage.columns(buffer=windows,
                                                           format=[fmt] * len(batch)))
            flusher.sent(windows.nbytes)
            keep_from = (int(batches[0][0]) - half) if batches else first + span.shape[1]
            span = span[:, keep_from - first:]
            first = keep_from
    full = to_uint8(averager.columns())
    rec.log(paths.MEL_FULL, rr.DepthImage(full, colormap="magma", depth_range=(0.0, 255.0)),
            static=True)


def _log_statics(rec: rr.RecordingStream, n_mels: int, sample_rate: float, half: int,
                 height: float, *, live: bool = True) -> None:
    rows, labels = mel_axis(n_mels, sample_rate)
    axes = ((paths.MEL_FULL_AXIS, MEL_FULL_COLUMNS),
            *([(paths.MEL_LIVE_AXIS, 2 * half)] if live else []))
    for entity, width in axes:
        rec.log(entity, rr.Points2D(np.column_stack([np.full(rows.size, width * 0.06), rows]),
                                    labels=labels, radii=0.5, colors=AXIS_COLOR,
                                    show_labels=True), static=True)
    rec.log(paths.MEL_FULL_CURSOR, rr.LineStrips2D.from_fields(colors=CURSOR_COLOR, radii=1.0),
            static=True)
    if live:
        rec.log(paths.MEL_LIVE_CURSOR, rr.LineStrips2D([[(half, 0.0), (half, height)]],
                                                       colors=CURSOR_COLOR, radii=0.4),
                static=True)
        rec.log(paths.MEL_LIVE, rr.DepthImage.from_fields(colormap="magma",
                                                          depth_range=(0.0, 255.0)), static=True)


class _ColumnAverager:
    """``signals.spectrogram.downsample_frames(db, MEL_FULL_COLUMNS)`` of columns given in
    blocks, stretched to :data:`MEL_FULL_COLUMNS` (nearest column): column x of the result
    shows audio second x / MEL_FULL_COLUMNS * duration."""

    def __init__(self, n_frames: int, n_mels: int) -> None:
        self.n_frames = n_frames
        self.factor = 1 if n_frames <= MEL_FULL_COLUMNS else -(-n_frames // MEL_FULL_COLUMNS)
        self.usable = n_frames - n_frames % self.factor
        self._carry = np.zeros((n_mels, 0), np.float32)
        self._seen = 0
        self._out: list[npt.NDArray[np.float32]] = []

    def push(self, db: npt.NDArray[np.float32]) -> None:
        if self.factor == 1:
            self._out.append(db)
            return
        carry = np.concatenate((self._carry, db), axis=1)
        start = self._seen - self._carry.shape[1]  # frame index of carry[:, 0]
        self._seen += db.shape[1]
        whole = min(carry.shape[1], max(0, self.usable - start)) // self.factor * self.factor
        if whole:
            groups = np.ascontiguousarray(carry[:, :whole])
            self._out.append(groups.reshape(carry.shape[0], -1, self.factor).mean(axis=2))
        self._carry = carry[:, whole:]

    def columns(self) -> npt.NDArray[np.float32]:
        parts = list(self._out)
        if self.factor > 1 and self._carry.shape[1]:  # the frames past the last whole group
            parts.append(self._carry.mean(axis=1, keepdims=True))
        averaged = np.concatenate(parts, axis=1).astype(np.float32)
        return averaged[:, (np.arange(MEL_FULL_COLUMNS) * averaged.shape[1]) // MEL_FULL_COLUMNS]


def mel_axis(n_mels: int, sample_rate: float) -> tuple[npt.NDArray[np.float64], list[str]]:
    """(image row, label) of each frequency in :data:`MEL_AXIS_HZ` below ``sr / 2``: the
    row (pixels from the top, low frequencies at the bottom) of the mel band centred there."""
    top = sample_rate / 2
    centres = np.linspace(float(hz_to_mel(0.0)), float(hz_to_mel(top)), n_mels + 2)[1:-1]
    wanted = [f for f in MEL_AXIS_HZ if f < top]
    band = np.interp(hz_to_mel(np.asarray(wanted, np.float64)), centres, np.arange(n_mels))
    labels = [f"{f // 1000} kHz" if f >= 1000 else f"{f} Hz" for f in wanted]
    return n_mels - 1 - band + 0.5, labels

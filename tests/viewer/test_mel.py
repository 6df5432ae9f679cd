"""The spectrogram panels from the audio in blocks: the same recording as from the whole
spectrogram, read back from real .rrd files, without holding the whole spectrogram."""

from __future__ import annotations

import tempfile
import tracemalloc
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.session.timebase import Timebase
from contact_viewer.signals.spectrogram import mel_spectrogram_blocks, stft_frames
from contact_viewer.viewer import flushing
from contact_viewer.viewer.mel import (
    MEL_CACHE_BYTES,
    MEL_FULL_COLUMNS,
    MEL_LIVE_BATCH,
    MelBackground,
    MelFirstPass,
    log_mel,
    log_mel_stream,
)

RATE = 8000
TB = Timebase(start_ns=5_000_000_000, audio_start_ns=5_100_000_000, sample_rate=RATE)
MEL_ENTITIES = (paths.MEL_FULL, paths.MEL_LIVE, paths.MEL_FULL_CURSOR, paths.MEL_FULL_AXIS,
                paths.MEL_LIVE_AXIS, paths.MEL_LIVE_CURSOR)


def _signal(seconds: float, seed: int = 0) -> np.ndarray:
    """Noise with a louder tone burst in the middle (a spectrogram with structure)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    y = rng.standard_normal(n).astype(np.float32) * 0.01
    t = np.arange(n) / RATE
    burst = (t > seconds * 0.4) & (t < seconds * 0.6)
    y[burst] += (0.5 * np.sin(2 * np.pi * 1200 * t[burst])).astype(np.float32)
    return y


def _blocks(y: np.ndarray, size: int):  # type: ignore[no-untyped-def]
    return lambda: (y[i:i + size] for i in range(0, y.size, size))


def _contents(rrd: Path) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        if chunk.entity_path not in MEL_ENTITIES:
            continue
        batch = pa.Table.from_batches([chunk.to_record_batch()])
        for name in batch.column_names:
            if "RowId" not in name:
                out.setdefault(f"{chunk.entity_path} {name}", []).extend(
                    str(v) for v in batch[name].to_pylist())
    return out


def _record(tmp_path: Path, name: str, log) -> Path:  # type: ignore[no-untyped-def]
    rec = rr.RecordingStream(paths.APP_ID, recording_id=name)
    rec.set_log_time_enabled(False)
    out = tmp_path / f"{name}.rrd"
    rec.save(str(out))
    log(rec)
    rec.flush()
    rec.disconnect()
    return out


@pytest.mark.parametrize("cache_bytes", [MEL_CACHE_BYTES, 0, 300_000])  # 300 KB: part kept
def test_streamed_panels_are_the_whole_spectrograms(tmp_path: Path, cache_bytes: int) -> None:
    # 40 s: more frames than MEL_FULL_COLUMNS (averaged groups, a partial last one), and many
    # mel batches (block_frames=64), the live windows' batches spanning several of them.
    y = _signal(40.0)
    n_frames = stft_frames(y.size, n_fft=1024, hop_length=256)
    assert n_frames > MEL_FULL_COLUMNS and n_frames % (-(-n_frames // MEL_FULL_COLUMNS))
    whole = mel_spectrogram_blocks(_blocks(y, 3000)(), RATE, block_frames=64)
    a = _record(tmp_path, "whole", lambda rec: log_mel(rec, whole, TB))
    b = _record(tmp_path, "stream", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=cache_bytes))
    ours, theirs = _contents(b), _contents(a)
    assert set(ours) == set(theirs) and any(k.startswith(paths.MEL_LIVE) for k in ours)
    for key in theirs:
        assert sorted(ours[key]) == sorted(theirs[key]), key
    # the burst is in the picture: its columns brighter than the quiet ones
    full = np.asarray(RrdReader(b).stream().filter(content=paths.MEL_FULL).to_chunks()[0]
                      .to_record_batch().column("DepthImage:buffer").to_pylist()[0],
                      np.uint8).reshape(128, MEL_FULL_COLUMNS)
    assert full[:, 450:550].max(axis=0).mean() > full[:, :100].max(axis=0).mean() + 50


@pytest.mark.parametrize("cache_bytes", [MEL_CACHE_BYTES, 300_000])  # 300 KB: part kept
def test_the_first_pass_made_while_reading_logs_what_the_streamed_one_does(
        tmp_path: Path, cache_bytes: int) -> None:
    """MelBackground, fed blocks of other lengths than the second pass reads (a bag's
    messages), on its own thread: the same panels as log_mel_stream making its own pass."""
    y = _signal(40.0, seed=5)
    background = MelBackground(block_frames=64, cache_bytes=cache_bytes)
    for start in range(0, y.size, 1024 * 7):
        background.push(start, y[start:start + 1024 * 7], RATE)
    first = background.result()
    assert first is not None and first.done and first.n_samples == y.size
    # past the cache, the columns are set aside in a file, not computed again
    assert bool(first.set_aside) == (cache_bytes < MEL_CACHE_BYTES) and first.resume is None
    a = _record(tmp_path, "own", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=cache_bytes))
    b = _record(tmp_path, "read", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=cache_bytes,
        first_pass=first))
    assert _contents(a) == _contents(b)


def test_columns_that_cannot_be_set_aside_are_computed_again(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A temporary folder where no file can be made (here one removed): the columns past
    the cache are computed again from where it failed, the same panels; the
    file of those set aside is gone once read back."""
    y = _signal(40.0, seed=7)
    kept = MelFirstPass(RATE, block_frames=64, cache_bytes=300_000)
    for block in _blocks(y, 3000)():
        kept.push(block)
    kept.finish()
    assert kept.set_aside and kept.resume is None
    a = _record(tmp_path, "aside", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=300_000,
        first_pass=kept))
    assert kept._file is None and not kept.set_aside  # closed: its file removed
    gone = tmp_path / "gone"  # the temporary folder, removed
    monkeypatch.setenv("TMPDIR", str(gone))
    monkeypatch.setattr(tempfile, "tempdir", str(gone))  # what gettempdir() gives now
    again = MelFirstPass(RATE, block_frames=64, cache_bytes=300_000)
    for block in _blocks(y, 3000)():
        again.push(block)
    again.finish()
    assert not again.set_aside and again.resume is not None
    b = _record(tmp_path, "again", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=300_000,
        first_pass=again))
    assert _contents(a) == _contents(b)


def test_a_first_pass_of_other_samples_is_not_used(tmp_path: Path) -> None:
    """A gap in what the reader handed over gives no pass; a pass over fewer samples (or
    other settings) than the second pass reads is made again, not used."""
    y = _signal(6.0, seed=6)
    gapped = MelBackground()
    gapped.push(0, y[:4000], RATE)
    gapped.push(5000, y[5000:], RATE)
    assert gapped.result() is None
    assert MelBackground().result() is None  # no audio at all
    short = MelBackground(block_frames=64)
    short.push(0, y[: y.size // 2], RATE)
    partial = short.result()
    assert partial is not None and partial.n_samples == y.size // 2
    a = _record(tmp_path, "own", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64))
    b = _record(tmp_path, "partial", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, first_pass=partial))
    assert _contents(a) == _contents(b)


def test_a_short_signal_in_one_block(tmp_path: Path) -> None:
    y = _signal(3.0, seed=2)  # fewer frames than MEL_FULL_COLUMNS: stretched, not averaged
    whole = mel_spectrogram_blocks([y], RATE)
    a = _record(tmp_path, "whole", lambda rec: log_mel(rec, whole, TB))
    b = _record(tmp_path, "stream", lambda rec: log_mel_stream(
        rec, lambda: [y], y.size, RATE, TB))
    assert _contents(a) == _contents(b)


def test_the_whole_spectrogram_is_never_held(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """Past its cache, what logging from blocks allocates at its peak (Python side, traced)
    does not grow with the signal as the spectrogram does (128 float32 a frame: 20 MB more
    from 2.5 to 10 min at 22.05 kHz): batches and windows only. The windows sent wait in
    the file sink's queue until the next flush: every MiB here, so that how far the writer
    lags stays well under the growth looked for."""
    monkeypatch.setattr(flushing, "FLUSH_BYTES", 1 << 20)
    rate = 22050
    tb = Timebase(start_ns=0, audio_start_ns=0, sample_rate=rate)
    rec = rr.RecordingStream(paths.APP_ID, recording_id="bounded")
    rec.save(str(tmp_path / "bounded.rrd"))
    peaks = {}
    # Past 6 min the STFT takes scipy's FFT (``signals.spectrogram.FAST_FFT_FROM_FRAME``):
    # imported here, so that only the 600 s signal would not count its import.
    import scipy.fft
    scipy.fft.rfft(np.zeros((2, 1024), np.float32), axis=-1)
    tracemalloc.start()
    try:
        for seconds in (1.0, 150.0, 600.0):  # the first: first-call allocations
            y = np.random.default_rng(4).standard_normal(int(seconds * rate)).astype(np.float32)
            tracemalloc.reset_peak()
            base, _ = tracemalloc.get_traced_memory()
            log_mel_stream(rec, _blocks(y, 1 << 16), y.size, rate, tb, block_frames=512,
                           cache_bytes=4 << 20)
            peaks[seconds] = tracemalloc.get_traced_memory()[1] - base
            del y
    finally:
        tracemalloc.stop()
        rec.flush()
        rec.disconnect()
    grown = 128 * 4 * (stft_frames(int(600 * rate), n_fft=1024, hop_length=256)
                       - stft_frames(int(150 * rate), n_fft=1024, hop_length=256))
    assert peaks[600.0] - peaks[150.0] < grown / 10, (peaks, grown)


def test_the_whole_bag_cursor_is_a_vertical_line_every_tenth_of_a_second(tmp_path: Path
                                                                          ) -> None:
    """One row per 1 / MEL_CURSOR_RATE_HZ s of audio, at that audio time, each a strip from
    the bottom to the top of the whole-bag image at that time's column (read back as written
    by the numpy path)."""
    y = _signal(3.0, seed=3)
    rrd = _record(tmp_path, "cursor", lambda rec: log_mel_stream(
        rec, lambda: [y], y.size, RATE, TB))
    n_frames = stft_frames(y.size, n_fft=1024, hop_length=256)
    duration_s = n_frames * 256 / RATE
    cursor_s = np.arange(0.0, duration_s, 0.1)
    chunks = RrdReader(rrd).stream().filter(content=paths.MEL_FULL_CURSOR).to_chunks()
    table = pa.Table.from_batches([b for b in (c.to_record_batch() for c in chunks)
                                   if "LineStrips2D:strips" in b.schema.names])
    strips = table.column("LineStrips2D:strips").to_pylist()
    assert len(strips) == cursor_s.size > 20
    x = cursor_s / duration_s * MEL_FULL_COLUMNS
    assert all(row == [[[float(np.float32(xi)), 0.0], [float(np.float32(xi)), 128.0]]]
               for row, xi in zip(strips, x, strict=True))
    times = np.asarray(table.column(paths.SECONDS_TIMELINE).cast(pa.int64()).to_pylist())
    assert np.array_equal(np.sort(times), TB.audio_s_to_ns(cursor_s) - TB.start_ns)


def test_the_products_run_on_one_blas_thread_and_the_count_comes_back(tmp_path: Path
                                                                        ) -> None:
    """While the panels are computed BLAS has one thread (its others would spin between
    the batches' products); afterwards the count it had."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads() -> list[int]:
        return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]

    y = _signal(3.0, seed=5)
    seen: list[list[int]] = []

    def blocks():  # type: ignore[no-untyped-def]
        seen.append(blas_threads())  # called by the pass itself, inside its BLAS limit
        return [y]

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        assert before and all(n == 2 for n in before)
        _record(tmp_path, "threads", lambda rec: log_mel_stream(rec, blocks, y.size, RATE, TB))
        assert blas_threads() == before
    assert seen and all(counts == [1] * len(before) for counts in seen)


def test_the_panels_are_the_spectrograms_columns_averaged_and_windowed(tmp_path: Path) -> None:
    """An oracle apart from ``_log_columns`` (which ``log_mel`` and ``log_mel_stream`` share):
    the whole-bag image is ``downsample_frames`` of the dB image stretched to
    MEL_FULL_COLUMNS, and each cursor window is the zero-padded uint8 image's ``2 * half``
    columns centred on its frame."""
    from contact_viewer.signals.spectrogram import downsample_frames, to_uint8
    from contact_viewer.viewer.mel import MEL_LIVE_RATE_HZ, MEL_LIVE_WINDOW_S

    y = _signal(40.0, seed=6)
    mel = mel_spectrogram_blocks(_blocks(y, 3000)(), RATE, block_frames=64)
    rrd = _record(tmp_path, "oracle", lambda rec: log_mel_stream(
        rec, _blocks(y, 3000), y.size, RATE, TB, block_frames=64, cache_bytes=300_000))
    averaged = downsample_frames(mel.db, MEL_FULL_COLUMNS)
    want_full = to_uint8(averaged[:, (np.arange(MEL_FULL_COLUMNS) * averaged.shape[1])
                                  // MEL_FULL_COLUMNS])
    full = np.asarray(RrdReader(rrd).stream().filter(content=paths.MEL_FULL).to_chunks()[0]
                      .to_record_batch().column("DepthImage:buffer").to_pylist()[0],
                      np.uint8).reshape(want_full.shape)
    np.testing.assert_array_equal(full, want_full)

    half = round(MEL_LIVE_WINDOW_S / 2 / mel.hop_s)
    padded = np.pad(to_uint8(mel.db), ((0, 0), (half, half)))
    step = max(1, round(1.0 / MEL_LIVE_RATE_HZ / mel.hop_s))
    centres = np.arange(0, mel.n_frames, step)
    chunks = [c.to_record_batch() for c in RrdReader(rrd).stream().filter(
        content=paths.MEL_LIVE).to_chunks() if not c.is_static]
    table = pa.Table.from_batches([b for b in chunks if "DepthImage:buffer" in b.schema.names])
    times = np.asarray(table.column(paths.TIMELINE).cast(pa.int64()).to_pylist())
    buffers = table.column("DepthImage:buffer").to_pylist()
    order = np.argsort(times, kind="stable")
    assert len(buffers) == centres.size
    np.testing.assert_array_equal(times[order], TB.audio_s_to_ns(centres * mel.hop_s))
    for i, c in zip(order, centres, strict=True):
        np.testing.assert_array_equal(np.asarray(buffers[i][0], np.uint8),
                                      padded[:, c:c + 2 * half].ravel())


def test_the_cursor_windows_are_flushed_as_they_are_sent(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """An hour's cursor windows are ~400 MB: each batch counts towards a flush of the
    recording (``viewer.flushing.Flusher``), so they do not wait in the sink's queue."""
    from contact_viewer.viewer import flushing

    class Counting(rr.RecordingStream):
        flushes = 0

        def flush(self, *, timeout_sec: float = 1e38) -> None:
            self.flushes += 1
            super().flush(timeout_sec=timeout_sec)

    monkeypatch.setattr(flushing, "FLUSH_BYTES", 1)  # a flush a batch
    rate = 22050
    y = np.random.default_rng(6).standard_normal(150 * rate).astype(np.float32)
    rec = Counting(paths.APP_ID, recording_id="mel-flushes")
    rec.save(str(tmp_path / "flushes.rrd"))
    log_mel_stream(rec, _blocks(y, 1 << 16), y.size, rate,
                   Timebase(start_ns=0, audio_start_ns=0, sample_rate=rate))
    # 150 s at 5 windows a second: 750 windows, in batches of 300
    assert rec.flushes == -(-750 // MEL_LIVE_BATCH) == 3
    rec.disconnect()

"""The waveform as each millisecond's lowest and highest sample, logged block by block and read
back from a real .rrd."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.session.timebase import Timebase
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.waveform import (
    WaveformLogger,
    bin_samples,
    log_waveform,
    minmax_points,
)

RATE = 22050
TB = Timebase(start_ns=1_000_000_000, audio_start_ns=1_250_000_000, sample_rate=RATE)


def _signal(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal(n) * 0.1).astype(np.float32)


def test_bins_are_a_millisecond() -> None:
    assert bin_samples(22050) == 22 and bin_samples(44100) == 44 and bin_samples(16000) == 16
    assert bin_samples(1000) == 1


def test_each_bin_gives_its_lowest_and_highest_sample_in_time_order() -> None:
    y = _signal(1000)
    y[220:242] = 0.25  # a flat bin: one point
    index, values = minmax_points(y, 22)
    assert np.all(np.diff(index) > 0)
    np.testing.assert_array_equal(values, y[index])
    for k in range(-(-y.size // 22)):
        b = y[k * 22:(k + 1) * 22]
        got = index[(index >= k * 22) & (index < (k + 1) * 22)]
        want = {k * 22 + int(b.argmin()), k * 22 + int(b.argmax())}
        assert set(got.tolist()) == want, k
    assert (index // 22 == 10).sum() == 1
    assert index[-1] >= 990, "the last, partial bin is kept"


def test_two_samples_a_bin_or_fewer_keep_every_sample() -> None:
    y = _signal(7)
    for step in (1, 2):
        index, values = minmax_points(y, step)
        np.testing.assert_array_equal(index, np.arange(7))
        np.testing.assert_array_equal(values, y)


def _read(rrd: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    times, values = [], []
    for chunk in RrdReader(rrd).stream().filter(content=entity).to_chunks():
        if chunk.is_static:
            continue
        batch = pa.Table.from_batches([chunk.to_record_batch()])
        times.append(batch[paths.TIMELINE].cast(pa.int64()).to_numpy())
        values.append(pc.list_flatten(batch["Scalars:scalars"]).to_numpy())
    t, v = np.concatenate(times), np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _save(tmp_path: Path, name: str) -> tuple[rr.RecordingStream, Path]:
    rec = rr.RecordingStream(paths.APP_ID, recording_id=name)
    out = tmp_path / f"{name}.rrd"
    rec.save(str(out))
    return rec, out


def test_blocks_of_any_size_log_the_whole_signals_points(tmp_path: Path) -> None:
    y = _signal(50_000, seed=3)
    rec, whole = _save(tmp_path, "whole")
    assert log_waveform(rec, y, TB, paths.AUDIO_WAVEFORM) > 0
    rec.flush()
    rec.disconnect()

    rec, blocks = _save(tmp_path, "blocks")
    logger = WaveformLogger(rec, paths.AUDIO_WAVEFORM)
    cuts = [0, 1, 23, 4096, 4100, 30_001, y.size]
    for a, b in itertools.pairwise(cuts):
        # stereo blocks: the channels' mean is the signal
        logger.add(a, np.stack([y[a:b] - 0.5, y[a:b] + 0.5], axis=1), TB)
        assert logger._carry.size < bin_samples(RATE), "at most one bin waits"
    logger.close()
    rec.flush()
    rec.disconnect()

    t_whole, v_whole = _read(whole, paths.AUDIO_WAVEFORM)
    t_blocks, v_blocks = _read(blocks, paths.AUDIO_WAVEFORM)
    np.testing.assert_array_equal(t_blocks, t_whole)
    np.testing.assert_allclose(v_blocks, v_whole, atol=1e-6)
    index, values = minmax_points(y, bin_samples(RATE))
    np.testing.assert_array_equal(t_whole, TB.sample_to_ns(index))
    np.testing.assert_array_equal(v_whole, values.astype(np.float64))
    # about 2 points a millisecond, not 22
    assert 1.5 * y.size / 22 <= t_whole.size <= 2 * -(-y.size // 22)
    seconds = (t_whole - TB.start_ns) / NS_PER_S
    assert seconds[0] >= 0.25 and seconds[-1] <= 0.25 + y.size / RATE


def test_a_gap_between_blocks_ends_the_pending_bin(tmp_path: Path) -> None:
    y = _signal(100, seed=5)
    rec, out = _save(tmp_path, "gap")
    logger = WaveformLogger(rec, paths.AUDIO_WAVEFORM)
    logger.add(0, y[:30], TB)  # bins 0-21, then 22-29 wait
    logger.add(1000, y[30:], TB)  # not contiguous: 22-29 are logged as their own bin
    logger.close()
    rec.flush()
    rec.disconnect()
    t, _ = _read(out, paths.AUDIO_WAVEFORM)
    index = np.round((t - TB.audio_start_ns) * RATE / NS_PER_S).astype(np.int64)
    assert np.all(index[index < 1000] < 30) and index[index >= 1000].min() >= 1000
    assert ((index >= 22) & (index < 30)).sum() in (1, 2)

"""viewer.log: frames are not held while a bag is logged, the clip's WAV and its parts."""

from __future__ import annotations

import io
import wave
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from counting_recording import CountingFlushes
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.types import WrenchStream
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer import flushing, log
from contact_viewer.viewer.log import (
    FORCE_BLOCK,
    log_audio_clip,
    wav_from_blocks,
    wav_parts,
)


@pytest.mark.parametrize("series", [True, False])
def test_the_force_is_flushed_every_flush_bytes_and_reaches_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, series: bool) -> None:
    """What is logged after the bag is read goes through a ``Flusher`` too: the force's
    4 series (or the strip's |F| alone) flushed once each ``FLUSH_BYTES`` sent."""
    n = 5 * FORCE_BLOCK + 123
    row_bytes = 8 * (16 if series else 3)  # a value and two times, per entity sent
    monkeypatch.setattr(flushing, "FLUSH_BYTES", 2 * FORCE_BLOCK * row_bytes)
    rng = np.random.default_rng(5)
    wrench = WrenchStream(t_ns=np.arange(n, dtype=np.int64) * 4_000_000,
                          values=rng.normal(size=(n, 6)), topic="/ft")
    out = tmp_path / "force.rrd"
    rec = CountingFlushes(paths.APP_ID, recording_id=f"force-{series}")
    rec.save(str(out))
    log.log_force(rec, wrench, Timebase(start_ns=0, audio_start_ns=0, sample_rate=22050),
                  series=series)
    assert rec.flushes == 2  # after blocks 2 and 4 (the 6th, partial, does not fill a third)
    rec.flush()
    rec.disconnect()
    rows = sum(c.to_record_batch().num_rows for c in RrdReader(out).stream().filter(
        content=paths.FORCE_XYZ if series else paths.STRIP_FORCE).to_chunks()
        if not c.is_static)
    assert rows == n


def test_the_wav_built_in_place_is_the_file_the_wave_module_writes() -> None:
    # the oracle: the conversion as the wave module wrote it before the WAV was built in place
    rng = np.random.default_rng(7)
    y = (rng.standard_normal(3 * 1000 + 17) * 0.7).astype(np.float32)  # peak > 1: normalised
    blocks = [y[i:i + 1000] for i in range(0, y.size, 1000)]
    scale = 1.0 / float(np.abs(y).max())
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.setnframes(5 + y.size)
        w.writeframesraw(bytes(10))
        for block in blocks:
            scaled = np.asarray(block, np.float64) * scale
            w.writeframesraw((np.clip(scaled, -1.0, 1.0) * 32767).astype("<i2").tobytes())
    built = wav_from_blocks(lambda: iter(blocks), y.size, 16000, lead=5)
    assert built.dtype == np.uint8
    assert built.tobytes() == buf.getvalue()
    assert _wav(y, 16000, lead=5) == buf.getvalue()  # one block: the same file


def _wav(y: np.ndarray, sample_rate: int, lead: int = 0) -> bytes:
    """The WAV of ``y`` given as one block."""
    return wav_from_blocks(lambda: iter([y]), y.size, sample_rate, lead).tobytes()


def test_the_clip_is_16_bit_pcm_after_its_lead_of_silence() -> None:
    y = np.array([0.0, 0.5, -0.5, 1.0, -1.0, 0.25], np.float32)
    with wave.open(io.BytesIO(_wav(y, 22050, lead=3))) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, 22050)
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    np.testing.assert_array_equal(pcm, [0, 0, 0, 0, 16383, -16383, 32767, -32767, 8191])
    # louder than full scale: normalised to its peak
    with wave.open(io.BytesIO(_wav(np.array([2.0, -1.0], np.float32), 8000))) as w:
        np.testing.assert_array_equal(np.frombuffer(w.readframes(2), "<i2"), [32767, -16383])


def _pcm(wav: bytes) -> tuple[int, np.ndarray]:
    """(sample rate, samples) of a WAV file, read with the ``wave`` module."""
    with wave.open(io.BytesIO(wav)) as w:
        assert (w.getnchannels(), w.getsampwidth()) == (1, 2)
        return w.getframerate(), np.frombuffer(w.readframes(w.getnframes()), "<i2")


@pytest.mark.parametrize(("lead", "part"), [(0, 1000), (7, 1000), (2500, 1000), (5, 10_000),
                                            (0, 3333)])
def test_the_parts_are_the_one_wav_cut_at_whole_parts(lead: int, part: int) -> None:
    """Read back with the ``wave`` module, the parts are valid WAVs of ``part`` samples (the
    last shorter), starting at k * part, and one after the other the whole WAV's samples
    (peak-normalised with the whole signal's peak, here 1.6: a part's own would differ)."""
    rng = np.random.default_rng(3)
    y = (0.4 * rng.standard_normal(9001)).astype(np.float32)
    y[8000] = 1.6
    blocks = [y[:1234], y[1234:1235], y[1235:7000], y[7000:]]
    whole_rate, whole = _pcm(wav_from_blocks(lambda: iter(blocks), y.size, 16000, lead).tobytes())
    parts = list(wav_parts(lambda: iter(blocks), y.size, 16000, lead, part_samples=part))
    assert [first for first, _ in parts] == list(range(0, lead + y.size, part))
    pcms = [_pcm(wav.tobytes()) for _, wav in parts]
    assert all(rate == whole_rate == 16000 for rate, _ in pcms)
    assert [p.size for _, p in pcms[:-1]] == [part] * (len(pcms) - 1)
    assert 0 < pcms[-1][1].size <= part
    np.testing.assert_array_equal(np.concatenate([p for _, p in pcms]), whole)
    assert whole.size == lead + y.size and not whole[:lead].any()


def test_a_long_clip_is_logged_in_parts_at_their_first_samples_times(tmp_path: Path) -> None:
    """25 s of audio starting 0.5 s after the bag, in 10 s parts: three assets on the clip's
    entity, the first at the bag's start (with its 0.5 s of silence), the next at 10 s and
    20 s of the bag; their samples one after the other are the one clip's."""
    rate, start_ns = 8000, 1_700_000_000 * NS_PER_S
    tb = Timebase(start_ns=start_ns, audio_start_ns=start_ns + NS_PER_S // 2, sample_rate=rate)
    y = np.sin(np.linspace(0.0, 900.0, 25 * rate)).astype(np.float32)
    out = {}
    for name, part_s in (("parts", 10.0), ("one", 60.0)):
        rrd = tmp_path / f"{name}.rrd"
        rec = rr.RecordingStream(paths.APP_ID, recording_id=name)
        rec.save(rrd)
        log_audio_clip(rec, lambda: iter([y[:70_000], y[70_000:]]), y.size, tb, part_s=part_s)
        rec.flush()
        rec.disconnect()
        rows = []
        for chunk in RrdReader(rrd).stream().filter(content=paths.AUDIO_CLIP).to_chunks():
            batch = chunk.to_record_batch()
            times = batch.column(paths.TIMELINE).cast("int64").to_pylist()
            blobs = batch.column("AssetAudio:blob").to_pylist()
            rows += [(t, bytes(b[0])) for t, b in zip(times, blobs, strict=True)]
        out[name] = sorted(rows)
    assert [t for t, _ in out["parts"]] == [start_ns, start_ns + 10 * NS_PER_S,
                                           start_ns + 20 * NS_PER_S]
    assert [t for t, _ in out["one"]] == [start_ns]
    samples = [_pcm(wav)[1] for _, wav in out["parts"]]
    assert [s.size for s in samples] == [10 * rate, 10 * rate, 5 * rate + rate // 2]
    np.testing.assert_array_equal(np.concatenate(samples), _pcm(out["one"][0][1])[1])

"""Audio kept in its coding's compact form (``AudioStream.stored``) reads back as exactly the
float32 the bytes decoded to before (the oracle: the direct float32 decoding, copied here),
on every coding and on real bags; ``keep_audio=False`` counts without keeping."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from contact_viewer.streams.audio import (
    SAMPLE_FORMATS,
    SAMPLE_WIDTH,
    STORED_DTYPES,
    AudioFormat,
    decode_pcm,
    decode_stored,
    full_scale,
)
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import to_float32
from contact_viewer.synthetic import BagTruth

STEREO_OPTIONS = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")


def _oracle_float32(raw: bytes, fmt: AudioFormat) -> npt.NDArray[np.float32]:
    """``streams.audio.decode_pcm`` as it was before compact storage (bytes -> float32)."""
    buf = np.frombuffer(raw, dtype=np.uint8)
    buf = buf[:buf.size - buf.size % fmt.frame_bytes]
    dtype, scale = SAMPLE_FORMATS[fmt.sample_format]
    if fmt.sample_format == "S24LE":
        b = buf.reshape(-1, 3).astype(np.int32)
        ints = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        ints = np.where(ints >= 1 << 23, ints - (1 << 24), ints)
        values = ints.astype(np.float32) / np.float32(scale)
    elif fmt.sample_format == "U8":
        values = (buf.astype(np.float32) - 128.0) / 128.0
    else:
        arr = buf.view(dtype)
        values = (arr.astype(np.float32) if scale is None
                  else arr.astype(np.float32) / np.float32(scale))
    return values.reshape(-1, fmt.channels)


def _every_value_bytes(fmt: str, rng: np.random.Generator) -> bytes:
    """Bytes of many samples of ``fmt``: every 16-bit pattern for the narrow integer codings,
    random ones (with the extremes) otherwise."""
    width = SAMPLE_WIDTH[fmt]
    if width <= 2:
        patterns = np.arange(256 ** width, dtype=np.uint32)
        raw = np.stack([(patterns >> (8 * k)) & 0xFF for k in range(width)], axis=1)
        return raw.astype(np.uint8).tobytes()
    if fmt.startswith("F"):
        values = rng.uniform(-1.0, 1.0, 6000).astype(SAMPLE_FORMATS[fmt][0])
        return values.tobytes()
    raw = rng.integers(0, 256, 6000 * width, dtype=np.uint8)
    raw[:width] = 0x7F if fmt.endswith("BE") else 0xFF  # near the largest value
    return raw.tobytes()


@pytest.mark.parametrize("fmt", list(SAMPLE_FORMATS))
@pytest.mark.parametrize("channels", [1, 2])
def test_stored_samples_read_back_as_the_direct_float32_decoding(fmt: str, channels: int
                                                                 ) -> None:
    raw = _every_value_bytes(fmt, np.random.default_rng(len(fmt) + channels))
    audio_format = AudioFormat(8000, channels, fmt)
    stored = decode_stored(raw, audio_format)
    assert stored.dtype == np.dtype(STORED_DTYPES[fmt])
    # As compact as the coding (S24 widens to 4 bytes; F64 narrows to the float32 read).
    assert stored.dtype.itemsize == {"S24LE": 4, "F64LE": 4}.get(fmt, SAMPLE_WIDTH[fmt])
    oracle = _oracle_float32(raw, audio_format)
    np.testing.assert_array_equal(to_float32(stored, full_scale(fmt)), oracle)
    np.testing.assert_array_equal(decode_pcm(raw, audio_format), oracle)
    assert decode_pcm(raw, audio_format).dtype == np.float32


def test_a_bag_of_s16_audio_is_stored_as_int16(ros1_bag: BagTruth) -> None:
    audio = read_bag(ros1_bag.path).audio
    assert audio is not None and audio.format == "S16LE"
    assert audio.stored.dtype == np.int16 and audio.full_scale == 2.0**15
    assert audio.nbytes == 2 * audio.n_samples * audio.channels
    whole = audio.samples
    assert whole.dtype == np.float32
    np.testing.assert_array_equal(whole, audio.stored.astype(np.float32) / np.float32(32768))
    # Blocks (any size, the last one short) add up to the whole mono mix, bit for bit.
    for size in (1000, 65536, audio.n_samples + 5):
        blocks = list(audio.mono_blocks(size))
        assert [s for s, _ in blocks] == list(range(0, audio.n_samples, size))
        np.testing.assert_array_equal(np.concatenate([b for _, b in blocks]), audio.mono)
    np.testing.assert_array_equal(audio.block(-5, 3), whole[:3])
    assert audio.block(audio.n_samples, audio.n_samples + 10).shape == (0, audio.channels)


def test_float_audio_stays_float32_and_is_mixed_in_blocks(stereo_f32_bag: BagTruth) -> None:
    """sounddevice_ros-like float samples keep float32 (no smaller exact form)."""
    audio = read_bag(stereo_f32_bag.path, STEREO_OPTIONS).audio
    assert audio is not None and audio.stored.dtype == np.float32 and audio.full_scale is None
    assert audio.channels == 2
    mono = np.concatenate([b for _, b in audio.mono_blocks(4096)])
    np.testing.assert_array_equal(mono, audio.samples.mean(axis=1, dtype=np.float32))


def test_audio_counted_not_kept(ros1_bag: BagTruth) -> None:
    kept = read_bag(ros1_bag.path)
    counted = read_bag(ros1_bag.path, keep_audio=False)
    assert kept.audio is not None and counted.audio is not None
    assert counted.audio.n_samples == kept.audio.n_samples == ros1_bag.n_audio_samples
    assert (counted.audio.duration_s, counted.audio.t0_ns, counted.audio.format) == (
        kept.audio.duration_s, kept.audio.t0_ns, kept.audio.format)
    assert counted.warnings == kept.warnings
    assert not counted.audio.kept and counted.audio.nbytes == 0
    with pytest.raises(ValueError, match="counted, not kept"):
        counted.audio.block(0, 10)

"""The streaming envelope and mel (signals fed in blocks) equal the whole-array computation.

The oracles are the whole-array implementations as they were before the streaming ones
(copied verbatim here): the block-wise values must be the same bits, for blocks of any
length, including ones that split a frame, a hop, a batch of FFT frames, and one sample.
"""

from __future__ import annotations

import copy

import numpy as np
import numpy.typing as npt
import pytest

from contact_viewer.signals.envelope import (
    RmsStream,
    moving_average,
    rms,
    rms_blocks,
    smoothed_envelope,
    smoothed_envelope_blocks,
    smoothing_window,
)
from contact_viewer.signals.spectrogram import (
    MelStream,
    mel_filterbank,
    mel_spectrogram,
    mel_spectrogram_blocks,
    power_blocks,
    power_to_db,
    stft_frames,
)
from contact_viewer.synthetic.sounds import planted_signal

SR = 22050


def _oracle_rms(y: npt.NDArray[np.floating], frame_length: int, hop_length: int
                ) -> npt.NDArray[np.float32]:
    """``signals.envelope.rms`` before streaming: one cumulative sum over the whole signal."""
    y32 = np.asarray(y, dtype=np.float32)
    if y32.size == 0:
        return np.zeros(0, np.float32)
    pad = frame_length // 2
    padded = np.pad(y32, (pad, pad))
    power = np.concatenate(([0.0], np.cumsum(padded.astype(np.float64) ** 2)))
    n_frames = 1 + (padded.size - frame_length) // hop_length
    starts = np.arange(n_frames) * hop_length
    mean_power = (power[starts + frame_length] - power[starts]) / frame_length
    return np.sqrt(np.maximum(mean_power, 0.0)).astype(np.float32)


def _oracle_mel_db(y: npt.NDArray[np.floating], sr: float, n_mels: int, n_fft: int,
                   hop_length: int, block_frames: int) -> npt.NDArray[np.float32]:
    """``signals.spectrogram.mel_spectrogram(...).db`` before streaming (the whole signal
    padded and framed at once)."""
    filters = mel_filterbank(sr=sr, n_fft=n_fft, n_mels=n_mels)
    mel = np.empty((n_mels, stft_frames(len(y), n_fft=n_fft, hop_length=hop_length)),
                   dtype=np.float32)
    for start, power in power_blocks(y, n_fft=n_fft, hop_length=hop_length,
                                     block_frames=block_frames):
        mel[:, start:start + power.shape[0]] = filters @ power.T
    return power_to_db(mel)


def _leaf_recording(seconds: float, seed: int = 3) -> npt.NDArray[np.float32]:
    """A recording as the synthetic bags hold it: noise with leaf contacts planted."""
    y = planted_signal("leaf", ((0.4 * seconds, 0.6 * seconds),), seconds, SR,
                       rng=np.random.default_rng(seed))
    return np.clip(y, -1.0, 1.0).astype(np.float32)


def _cut(y: npt.NDArray[np.float32], sizes: list[int]) -> list[npt.NDArray[np.float32]]:
    """``y`` in consecutive blocks of the given sizes, repeated to the end."""
    out, start, k = [], 0, 0
    while start < y.size:
        out.append(y[start:start + sizes[k % len(sizes)]])
        start += sizes[k % len(sizes)]
        k += 1
    return out


#: Block sizes: one sample, shorter than a hop, a frame and a bit, the reader's block, odd.
BLOCKINGS = [[1], [127], [513, 1], [65536], [4093, 77, 100_000], [10**9]]


@pytest.mark.parametrize("sizes", BLOCKINGS)
@pytest.mark.parametrize(("frame_length", "hop_length"), [(512, 128), (511, 100), (64, 64)])
def test_rms_in_blocks_is_the_whole_array_rms(sizes: list[int], frame_length: int,
                                              hop_length: int) -> None:
    y = _leaf_recording(0.5 if sizes == [1] else 6.0)
    oracle = _oracle_rms(y, frame_length, hop_length)
    got = rms_blocks(_cut(y, sizes), frame_length=frame_length, hop_length=hop_length)
    assert got.dtype == np.float32 and got.shape == oracle.shape
    np.testing.assert_array_equal(got, oracle)  # the same bits, not only close
    np.testing.assert_array_equal(rms(y, frame_length=frame_length, hop_length=hop_length),
                                  oracle)


@pytest.mark.parametrize("n", [0, 1, 2, 63, 64, 65, 255, 256, 257, 1000])
def test_rms_stream_at_every_short_length(n: int) -> None:
    y = _leaf_recording(0.1)[:n]
    stream = RmsStream(frame_length=256, hop_length=64)
    parts = [stream.push(y[i:i + 10]) for i in range(0, n, 10)] + [stream.finish()]
    np.testing.assert_array_equal(np.concatenate(parts), _oracle_rms(y, 256, 64))
    assert stream.n_samples == n


def test_rms_stream_gives_each_frame_once_its_samples_are_in() -> None:
    """Frames come out as soon as the block that completes them is pushed: memory stays one
    block, and a frame is never given twice."""
    y = _leaf_recording(2.0)
    stream = RmsStream(frame_length=512, hop_length=128)
    first = stream.push(y[:1000])
    # Frame i ends at padded sample i * 128 + 512 = sample i * 128 + 256.
    assert first.size == (1000 - 256) // 128 + 1
    rest = stream.push(y[1000:])
    tail = stream.finish()
    assert first.size + rest.size + tail.size == 1 + y.size // 128
    assert tail.size == 2  # the frames reaching into the trailing padding
    assert stream._sums.size <= 512 + 1  # only the last frame's worth is kept


def test_smoothed_envelope_in_blocks_is_the_whole_array_one() -> None:
    y = _leaf_recording(8.0)
    oracle = moving_average(_oracle_rms(y, 512, 128), smoothing_window(SR, 128, 0.02))
    np.testing.assert_array_equal(smoothed_envelope_blocks(_cut(y, [7000, 65536]), SR), oracle)
    np.testing.assert_array_equal(smoothed_envelope(y, SR), oracle)


@pytest.mark.parametrize("sizes", [[1000], [65536], [333_333, 17], [10**9]])
@pytest.mark.parametrize(("n_fft", "hop_length", "block_frames"),
                         [(1024, 256, 4096), (1024, 256, 7), (512, 100, 64)])
def test_mel_in_blocks_is_the_whole_array_mel(sizes: list[int], n_fft: int, hop_length: int,
                                              block_frames: int) -> None:
    y = _leaf_recording(6.0)
    oracle = _oracle_mel_db(y, SR, 64, n_fft, hop_length, block_frames)
    got = mel_spectrogram_blocks(_cut(y, sizes), SR, n_mels=64, n_fft=n_fft,
                                 hop_length=hop_length, block_frames=block_frames)
    assert got.db.shape == oracle.shape and got.hop_s == hop_length / SR
    np.testing.assert_array_equal(got.db, oracle)
    np.testing.assert_array_equal(
        mel_spectrogram(y, SR, n_mels=64, n_fft=n_fft, hop_length=hop_length,
                        block_frames=block_frames).db, oracle)


@pytest.mark.parametrize("n", [0, 1, 511, 512, 513, 1023, 1024, 1025, 3000])
def test_mel_stream_short_signals(n: int) -> None:
    """Signals shorter than an FFT are padded to one, as the whole-array version does."""
    y = _leaf_recording(0.2)[:n]
    got = mel_spectrogram_blocks(_cut(y, [100]), SR, n_mels=32, block_frames=2)
    np.testing.assert_array_equal(got.db, _oracle_mel_db(y, SR, 32, 1024, 256, 2))


def test_mel_stream_holds_one_batch() -> None:
    """Whole batches come out as soon as their samples are in; the rest waits for finish."""
    y = _leaf_recording(4.0)
    stream = MelStream(SR, n_mels=32, block_frames=50)
    out = [stream.push(b) for b in _cut(y, [4000])]
    assert all(c.shape[1] % 50 == 0 for c in out)
    assert stream._held < 50 * 256 + 1024 + 4000
    out.append(stream.finish())
    assert sum(c.shape[1] for c in out) == stft_frames(y.size, n_fft=1024, hop_length=256)


def test_mel_stream_joins_its_samples_only_for_a_whole_batch() -> None:
    """Blocks that complete no batch wait as they came (not copied again at each push);
    a shallow copy taken before a push still computes what the stream would have."""
    y = _leaf_recording(2.0)
    stream = MelStream(SR, n_mels=32, block_frames=64)  # a batch: 63 * 256 + 1024 samples
    blocks = list(_cut(y, [1000] * 17))
    outs = [stream.push(b) for b in blocks[:16]]  # 512 padding + 16,000 samples
    assert all(o.shape[1] == 0 for o in outs) and len(stream._pieces) == 17
    before = copy.copy(stream)
    first = stream.push(blocks[16])
    assert first.shape[1] == 64 and len(stream._pieces) == 1
    np.testing.assert_array_equal(before.push(blocks[16]), first)


@pytest.mark.parametrize("sizes", [[1], [127], [513, 1], [4093, 77, 100_000]])
def test_blocks_against_librosa(sizes: list[int]) -> None:
    """The independent oracle: librosa on the whole array (close, not the same bits), for
    blockings that split a frame, a hop and a batch of FFT frames."""
    librosa = pytest.importorskip("librosa")
    y = _leaf_recording(0.3 if sizes == [1] else 3.0)
    blocks = _cut(y, sizes)
    ref_rms = librosa.feature.rms(y=y, frame_length=512, hop_length=128, center=True,
                                  pad_mode="constant")[0]
    np.testing.assert_allclose(rms_blocks(blocks, frame_length=512, hop_length=128), ref_rms,
                               rtol=1e-4, atol=1e-7)
    ref_mel = librosa.power_to_db(
        librosa.feature.melspectrogram(y=y, sr=SR, n_fft=1024, hop_length=256, n_mels=64),
        ref=np.max, top_db=80.0)
    got = mel_spectrogram_blocks(blocks, SR, n_mels=64, block_frames=7)
    assert got.db.shape == ref_mel.shape
    np.testing.assert_allclose(got.db, ref_mel, atol=2e-3)

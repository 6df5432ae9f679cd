"""The features model's per-frame features computed in blocks of spectrogram columns: the
same floor as the whole spectrogram's, the same features (bit for bit in one block; to
float32 rounding across blocks, where BLAS splits the products differently), and memory
that does not grow with the bag's spectrogram; window features from running sums kept at
the windows' edges (bit for bit), from a signal read in blocks."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from contact_viewer.model import features
from contact_viewer.model.config import ModelConfig
from contact_viewer.segments.windows import Window
from contact_viewer.synthetic.sounds import planted_signal

SR = 22050
CONFIG = ModelConfig()


def _recording(seconds: float) -> np.ndarray:
    y = planted_signal("trunk", ((0.3 * seconds, 0.6 * seconds),), seconds, SR,
                       rng=np.random.default_rng(11))
    return np.clip(y, -1, 1).astype(np.float32)


def _whole_spectrogram_features(y: np.ndarray, monkeypatch: pytest.MonkeyPatch) -> np.ndarray:
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", 10**9)
    return features.frame_features(y, SR, config=CONFIG)


def test_the_floor_from_blocks_is_the_whole_spectrograms(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    y = _recording(20.0)
    power = features._power_stft(y, CONFIG.features)
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", 100)
    whole = features.noise_floor(power, CONFIG.features)
    for chunk in (10**9, 7):  # the quiet frames' spectra at once, and seven at a time
        monkeypatch.setattr(features, "FLOOR_CHUNK_FRAMES", chunk)
        energy, floor = features._quiet_floor(y, CONFIG.features)
        np.testing.assert_array_equal(energy, power.sum(axis=0))
        np.testing.assert_array_equal(floor, whole)


def test_features_in_blocks_are_the_whole_spectrograms(monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    y = _recording(20.0)
    whole = _whole_spectrogram_features(y, monkeypatch)
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", 300)
    blocks = features.frame_features(y, SR, config=CONFIG)
    assert blocks.shape == whole.shape and blocks.dtype == np.float32
    np.testing.assert_allclose(blocks, whole, rtol=1e-5, atol=1e-4)
    # One block: the whole computation, to the bit.
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", whole.shape[0])
    np.testing.assert_array_equal(features.frame_features(y, SR, config=CONFIG), whole)


def test_features_hold_a_block_of_the_spectrogram_not_all(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """Not timed: tracemalloc's peak on five minutes of audio (26 MB as float32; its
    spectrogram 53 MB, held several times over when computed whole; in blocks: a padded
    copy of the signal and one block's arrays)."""
    y = _recording(300.0)

    def peak(block_frames: int) -> int:
        monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", block_frames)
        tracemalloc.start()
        try:
            features.frame_features(y, SR, config=CONFIG)
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    spectrogram_bytes = 513 * (1 + y.size // 256) * 4
    assert peak(10**9) > 3 * spectrogram_bytes
    assert peak(1024) < 0.7 * spectrogram_bytes  # a block and 1024 quiet frames, never 1/5


class _Reads:
    """A signal as a ``SampleSource``, remembering the longest stretch read."""

    def __init__(self, y: np.ndarray) -> None:
        self.y, self.longest = y, 0

    def __len__(self) -> int:
        return int(self.y.size)

    def read(self, start: int, stop: int) -> np.ndarray:
        self.longest = max(self.longest, stop - start)
        return self.y[start:stop].copy()


def _windows(seconds: float) -> list[Window]:
    starts = np.arange(0.0, seconds - CONFIG.window_s, 0.37)
    return [Window(i, float(s), float(s) + CONFIG.window_s, float(s) + CONFIG.window_s / 2,
                   None, None) for i, s in enumerate(starts)]


def _window_features_from_all_frames(y: np.ndarray, windows: list[Window]
                                     ) -> np.ndarray:
    """The oracle: every frame held, running sums over all of them (the former code)."""
    frames = features.frame_features(y, SR, config=CONFIG)
    hop_s = CONFIG.features.hop_length / CONFIG.sample_rate
    n = frames.shape[0]
    a = np.clip(np.ceil(np.array([w.start_s for w in windows]) / hop_s - 1e-6).astype(int), 0, n)
    b = np.clip(np.ceil(np.array([w.end_s for w in windows]) / hop_s - 1e-6).astype(int), 0, n)
    b = np.maximum(b, np.minimum(a + 1, n))
    c1 = np.vstack([np.zeros((1, frames.shape[1])), np.cumsum(frames, 0, dtype=np.float64)])
    c2 = np.vstack([np.zeros((1, frames.shape[1])),
                    np.cumsum(frames.astype(np.float64) ** 2, axis=0)])
    count = (b - a)[:, None].astype(np.float64)
    mean = (c1[b] - c1[a]) / count
    std = np.sqrt(np.maximum((c2[b] - c2[a]) / count - mean**2, 0.0))
    return np.hstack([mean, std]).astype(np.float32)


def test_window_features_from_sums_at_the_edges_are_all_frames_sums(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Running sums kept only at the windows' edges, over blocks of frames: to the bit."""
    y = _recording(20.0)
    windows = _windows(20.0)
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", 100)
    got = features.window_features(y, SR, windows, config=CONFIG)
    np.testing.assert_array_equal(got, _window_features_from_all_frames(y, windows))


def test_window_features_read_a_sample_source_in_blocks(monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    y = _recording(20.0)
    windows = _windows(20.0)
    monkeypatch.setattr(features, "FEATURE_BLOCK_FRAMES", 100)
    source = _Reads(y)
    got = features.window_features(source, SR, windows, config=CONFIG)
    np.testing.assert_array_equal(got, features.window_features(y, SR, windows, config=CONFIG))
    assert 0 < source.longest <= 100 * CONFIG.features.hop_length + CONFIG.features.n_fft

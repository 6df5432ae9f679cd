"""The numpy RMS envelope and moving average equal librosa's and scipy's on random signals."""

from __future__ import annotations

import numpy as np
import pytest

librosa = pytest.importorskip("librosa")
ndimage = pytest.importorskip("scipy.ndimage")

from contact_viewer.signals.envelope import moving_average, rms, smoothed_envelope  # noqa: E402


@pytest.mark.parametrize(
    ("n", "frame_length", "hop_length"),
    [(22050, 512, 128), (10_001, 1024, 256), (777, 512, 128), (300, 512, 128), (4096, 64, 64)],
)
def test_rms_equals_librosa(n: int, frame_length: int, hop_length: int) -> None:
    rng = np.random.default_rng(n + frame_length)
    # Noise with bursts, so the envelope varies over several orders of magnitude.
    y = (rng.normal(0.0, 0.01, n) * (1.0 + 50.0 * (rng.random(n) > 0.97))).astype(np.float32)

    ours = rms(y, frame_length=frame_length, hop_length=hop_length)
    ref = librosa.feature.rms(
        y=y, frame_length=frame_length, hop_length=hop_length, center=True, pad_mode="constant"
    )[0]

    assert ours.dtype == np.float32
    assert ours.shape == ref.shape == (1 + n // hop_length,)
    np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-7)


def test_rms_of_empty_signal_is_empty() -> None:
    assert rms(np.zeros(0, np.float32)).shape == (0,)


@pytest.mark.parametrize("window", [1, 2, 3, 4, 7, 10, 51])
def test_moving_average_equals_scipy_uniform_filter(window: int) -> None:
    rng = np.random.default_rng(window)
    x = rng.random(500).astype(np.float32) * 3.0 - 1.0

    ours = moving_average(x, window)
    ref = ndimage.uniform_filter1d(x.astype(np.float64), window, mode="nearest")

    assert ours.shape == x.shape
    np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-6)


def test_moving_average_window_longer_than_signal() -> None:
    x = np.array([1.0, 5.0, 2.0], np.float32)
    ref = ndimage.uniform_filter1d(x.astype(np.float64), 8, mode="nearest")
    np.testing.assert_allclose(moving_average(x, 8), ref, rtol=1e-6)


@pytest.mark.parametrize(("sr", "smoothing_s"), [(22050, 0.02), (44100, 0.05), (16000, 0.0)])
def test_smoothed_envelope_is_librosa_rms_then_uniform_filter(sr: int, smoothing_s: float) -> None:
    rng = np.random.default_rng(sr)
    y = rng.normal(0.0, 0.1, sr).astype(np.float32)
    window = max(1, round(smoothing_s * sr / 128))
    ref_rms = librosa.feature.rms(y=y, frame_length=512, hop_length=128, center=True,
                                  pad_mode="constant")[0]
    ref = ndimage.uniform_filter1d(ref_rms.astype(np.float64), window, mode="nearest")

    ours = smoothed_envelope(y, sr, frame_length=512, hop_length=128, smoothing_s=smoothing_s)

    np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-7)

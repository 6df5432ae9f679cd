"""The numpy power spectrogram, mel filterbank and mel spectrogram equal librosa's on random
signals; the model's features use them (no librosa imported)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

librosa = pytest.importorskip("librosa")

from contact_viewer.signals.spectrogram import (  # noqa: E402
    downsample_frames,
    hz_to_mel,
    mel_filterbank,
    mel_spectrogram,
    mel_to_hz,
    power_blocks,
    power_frames,
    power_spectrogram,
    power_to_db,
    stft_frames,
)


@pytest.mark.parametrize(
    ("sr", "n_fft", "n_mels", "fmin", "fmax"),
    [(22050, 1024, 128, 0.0, None), (44100, 2048, 64, 50.0, 16000.0), (16000, 512, 40, 0.0, None)],
)
def test_mel_filterbank_equals_librosa(
    sr: int, n_fft: int, n_mels: int, fmin: float, fmax: float | None
) -> None:
    ours = mel_filterbank(sr=sr, n_fft=n_fft, n_mels=n_mels, fmin=fmin, fmax=fmax)
    ref = librosa.filters.mel(sr=sr, n_fft=n_fft, n_mels=n_mels, fmin=fmin, fmax=fmax)
    assert ours.shape == ref.shape == (n_mels, 1 + n_fft // 2)
    np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-8)


def test_mel_scale_matches_librosa_and_inverts() -> None:
    hz = np.array([0.0, 100.0, 999.0, 1000.0, 1001.0, 4000.0, 11025.0])
    np.testing.assert_allclose(hz_to_mel(hz), librosa.hz_to_mel(hz), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(mel_to_hz(hz_to_mel(hz)), hz, rtol=1e-10, atol=1e-8)


@pytest.mark.filterwarnings("ignore:n_fft=.*is too large")
@pytest.mark.parametrize(
    ("sr", "n", "n_fft", "hop_length", "n_mels", "block_frames"),
    [
        (22050, 22050, 1024, 256, 128, 4096),
        (16000, 9001, 512, 128, 64, 7),  # several blocks, ragged last block
        (44100, 700, 1024, 256, 128, 4096),  # shorter than one FFT
    ],
)
def test_mel_spectrogram_equals_librosa(
    sr: int, n: int, n_fft: int, hop_length: int, n_mels: int, block_frames: int
) -> None:
    rng = np.random.default_rng(n)
    t = np.arange(n) / sr
    y = (0.3 * np.sin(2 * np.pi * 440.0 * t) + rng.normal(0.0, 0.05, n)).astype(np.float32)

    ours = mel_spectrogram(y, sr, n_mels=n_mels, n_fft=n_fft, hop_length=hop_length,
                           block_frames=block_frames)
    power = librosa.feature.melspectrogram(y=y, sr=sr, n_fft=n_fft, hop_length=hop_length,
                                           n_mels=n_mels)
    ref = librosa.power_to_db(power, ref=np.max, top_db=80.0)

    assert ours.db.shape == ref.shape
    assert ours.n_frames == ref.shape[1]
    assert ours.hop_s == pytest.approx(hop_length / sr)
    np.testing.assert_allclose(ours.db, ref, atol=2e-3)
    assert ours.db.max() == pytest.approx(0.0, abs=1e-6)


def test_power_to_db_equals_librosa() -> None:
    rng = np.random.default_rng(5)
    power = rng.random((16, 50)) ** 8  # spans many decades, so the top_db floor applies
    ours = power_to_db(power, top_db=60.0)
    ref = librosa.power_to_db(power, ref=np.max, top_db=60.0)
    np.testing.assert_allclose(ours, ref, atol=1e-4)
    assert ours.min() == pytest.approx(-60.0)


def test_downsample_frames_averages_groups() -> None:
    rng = np.random.default_rng(1)
    db = rng.random((4, 23)).astype(np.float32)
    out = downsample_frames(db, 5)
    factor = int(np.ceil(23 / 5))
    assert out.shape[1] <= 5
    np.testing.assert_allclose(out[:, 0], db[:, :factor].mean(axis=1), rtol=1e-6)
    np.testing.assert_allclose(out[:, -1], db[:, (out.shape[1] - 1) * factor:].mean(axis=1),
                               rtol=1e-6)
    assert downsample_frames(db, 100) is db


@pytest.mark.filterwarnings("ignore:n_fft=.*is too large")
@pytest.mark.parametrize(("n", "n_fft", "hop_length"),
                         [(16000, 1024, 256), (9001, 512, 128), (700, 1024, 256), (1, 64, 16)])
def test_power_spectrogram_equals_librosa_stft(n: int, n_fft: int, hop_length: int) -> None:
    rng = np.random.default_rng(n)
    y = rng.normal(0.0, 0.3, n).astype(np.float32)
    ref = np.abs(librosa.stft(y.astype(np.float64), n_fft=n_fft, hop_length=hop_length)) ** 2
    ours = power_spectrogram(y, n_fft=n_fft, hop_length=hop_length)
    assert ours.shape == ref.shape == (1 + n_fft // 2, stft_frames(n, n_fft=n_fft,
                                                                   hop_length=hop_length))
    assert ours.dtype == np.float32
    np.testing.assert_allclose(ours, ref, rtol=1e-3, atol=1e-5 * float(ref.max()))
    # Blocks tile the frames in order.
    starts = [(start, p.shape[0]) for start, p in
              power_blocks(y, n_fft=n_fft, hop_length=hop_length, block_frames=5)]
    assert [s for s, _ in starts] == list(range(0, ours.shape[1], 5))
    assert sum(k for _, k in starts) == ours.shape[1]
    # Chosen frames, in any order (the edges' zero padding included): the same rows.
    whole = np.concatenate([p for _, p in power_blocks(y, n_fft=n_fft, hop_length=hop_length)])
    picked = rng.permutation(whole.shape[0])[: max(1, whole.shape[0] // 3)]
    picked = np.concatenate([picked, [0, whole.shape[0] - 1]]).astype(np.int64)
    np.testing.assert_array_equal(
        power_frames(y, picked, n_fft=n_fft, hop_length=hop_length), whole[picked])


def test_model_features_use_this_spectrogram_without_librosa() -> None:
    """Predicting with a features model computes its STFT and mel here: librosa never loads."""
    assert _printed_by_a_new_python(
        "from contact_viewer.model.config import ModelConfig\n"
        "from contact_viewer.model.features import frame_features\n"
        "y = np.random.default_rng(0).normal(0, 0.1, 22050 * 2)\n"
        "f = frame_features(y, 22050, config=ModelConfig())\n"
        "assert f.shape[0] > 0 and np.isfinite(f).all()\n"
        "print(sorted(m for m in ('librosa', 'numba') if m in sys.modules))\n"
    ) == "[]"


def _printed_by_a_new_python(code: str) -> str:
    """What ``code`` prints in a Python of its own (``sys`` and ``numpy as np`` imported):
    which modules a computation imports can only be seen from a fresh start."""
    out = subprocess.run([sys.executable, "-c", "import sys, numpy as np\n" + code],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip()


@pytest.mark.parametrize("fast_from", [0, 7, 10**9])
def test_frames_on_both_sides_of_the_fast_fft_rule_equal_librosa_and_each_other(
        monkeypatch: pytest.MonkeyPatch, fast_from: int) -> None:
    """Frames from ``FAST_FFT_FROM_FRAME`` on go through scipy's FFT, those before through
    numpy's: both equal librosa's STFT, and a frame's row is the same bits from
    ``power_blocks`` (blocks straddling the rule), ``power_frames`` and ``MelStream``."""
    from contact_viewer.signals import spectrogram

    monkeypatch.setattr(spectrogram, "FAST_FFT_FROM_FRAME", fast_from)
    n_fft, hop = 512, 128
    y = np.random.default_rng(3).normal(0.0, 0.3, 4000).astype(np.float32)
    ref = np.abs(librosa.stft(y.astype(np.float64), n_fft=n_fft, hop_length=hop)) ** 2
    blocks = np.concatenate([p for _, p in power_blocks(y, n_fft=n_fft, hop_length=hop,
                                                        block_frames=4)])
    np.testing.assert_allclose(blocks.T, ref, rtol=1e-3, atol=1e-5 * float(ref.max()))
    picked = np.array([12, 0, 6, 7, 30, 3, 8, blocks.shape[0] - 1], np.int64)
    np.testing.assert_array_equal(power_frames(y, picked, n_fft=n_fft, hop_length=hop),
                                  blocks[picked])
    stream = spectrogram.MelStream(16000, n_mels=32, n_fft=n_fft, hop_length=hop,
                                   block_frames=4)
    columns = [stream.push(y[a:a + 333]) for a in range(0, y.size, 333)] + [stream.finish()]
    whole = mel_spectrogram(y, 16000, n_mels=32, n_fft=n_fft, hop_length=hop, block_frames=4)
    np.testing.assert_array_equal(stream.spectrogram(columns).db, whole.db)


def test_a_short_take_never_imports_scipy_fft() -> None:
    """Importing scipy.fft costs ~0.19 s: a 15 s take's spectrogram is made without it, an
    hour's from the rule's frame on with it."""
    assert _printed_by_a_new_python(
        "from contact_viewer.signals import spectrogram as s\n"
        "y = np.zeros(22050 * 15, np.float32)\n"
        "s.mel_spectrogram(y, 22050)\n"
        "short = 'scipy.fft' in sys.modules\n"
        "p = s.power_frames(y, np.array([s.FAST_FFT_FROM_FRAME]), n_fft=1024, hop_length=256)\n"
        "print(short, 'scipy.fft' in sys.modules, p.shape)\n"
    ) == "False True (1, 513)"

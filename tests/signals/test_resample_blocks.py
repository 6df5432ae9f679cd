"""Resampling in blocks equals resampling the whole signal, to the bit, and windows cut from
the blocks equal slices of the whole array (the dataset's WAV files)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from contact_viewer.signals.resample import SampleWindows, resample, resample_blocks
from contact_viewer.synthetic.sounds import planted_signal


def _recording(seconds: float = 5.0, sr: int = 22050) -> npt.NDArray[np.float32]:
    y = planted_signal("twig", ((1.0, 2.5),), seconds, sr, rng=np.random.default_rng(5))
    return np.clip(y, -1, 1).astype(np.float32)


def _blocks(y: npt.NDArray[np.float32], size: int) -> list[npt.NDArray[np.float32]]:
    return [y[i:i + size] for i in range(0, y.size, size)]


@pytest.mark.parametrize("size", [1000, 65536, 10**7])
@pytest.mark.parametrize(("sr", "target"), [(22050, 16000), (44100, 16000), (16000, 16000)])
def test_resampling_in_blocks_is_resampling_the_whole(size: int, sr: int, target: int) -> None:
    y = _recording(sr=sr)
    whole = resample(y, sr, target)
    got = np.concatenate(list(resample_blocks(_blocks(y, size), sr, target)))
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, whole)


def test_windows_cut_from_blocks_are_slices_of_the_whole() -> None:
    y = _recording()
    whole = resample(y, 22050, 16000)
    n = whole.size
    # Overlapping windows in order of their starts, the last ones running past the end.
    length = 16000
    windows = [(s, s + length) for s in range(0, n + 1, 4000)]
    cutter = SampleWindows(resample_blocks(_blocks(y, 7000), 22050, 16000))
    for k, (start, stop) in enumerate(windows):
        later = windows[k + 1][0] if k + 1 < len(windows) else stop
        got_start, got = cutter.cut(start, stop, keep_from=later)
        want_start, want_stop = min(start, n - (stop - start)), min(stop, n)
        assert got_start == want_start
        np.testing.assert_array_equal(got, whole[want_start:want_stop])
        # Only what the windows still to come need is held (a window and a block or so).
        assert cutter._buffer.size <= length + 7000 * 2
    assert cutter.size == n


def test_a_window_let_go_is_refused() -> None:
    cutter = SampleWindows(_blocks(_recording(1.0), 1000))
    cutter.cut(5000, 6000)
    with pytest.raises(ValueError, match="out of order"):
        cutter.cut(100, 200)

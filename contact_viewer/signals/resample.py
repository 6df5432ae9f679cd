"""Sample-rate conversion (soxr, the resampler librosa itself uses), one function for all."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def resample(y: npt.NDArray[np.floating], sr: float, target_sr: float) -> npt.NDArray[np.float32]:
    """Mono ``y`` (shape (n,)) from ``sr`` to ``target_sr`` Hz, soxr high quality.

    A no-op (float32 view) when the rates agree to the hertz.
    """
    y32 = np.ascontiguousarray(y, dtype=np.float32)
    if round(sr) == round(target_sr):
        return y32
    import soxr

    return np.asarray(soxr.resample(y32, float(sr), float(target_sr), quality="HQ"), np.float32)

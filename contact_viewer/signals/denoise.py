"""Spectral-gating denoise against a noise reference (noisereduce), applied once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ConfigError


def load_noise_reference(path: Path, sr: int) -> npt.NDArray[np.float32]:
    """Read a noise reference WAV as mono float32 at ``sr`` Hz (resampled if needed)."""
    import soundfile

    from contact_viewer.signals.resample import resample

    try:
        data, file_sr = soundfile.read(str(path), dtype="float32", always_2d=True)
    except (OSError, RuntimeError) as err:
        raise ConfigError(f"cannot read noise reference: {err}", path=path) from err
    mono = data.mean(axis=1)
    if mono.size == 0:
        raise ConfigError("noise reference is empty", path=path)
    if file_sr != sr:
        mono = resample(mono, file_sr, sr)
    return np.ascontiguousarray(mono, dtype=np.float32)


def denoise(y: npt.NDArray[np.floating], sr: int, noise: npt.NDArray[np.floating]
            ) -> npt.NDArray[np.float32]:
    """Non-stationary spectral gating of ``y`` (mono, Hz ``sr``) against ``noise``.

    The authors' settings: ``prop_decrease=1.0, stationary=False``.
    """
    import noisereduce

    out = noisereduce.reduce_noise(y=np.asarray(y, np.float32), sr=sr,
                                   y_noise=np.asarray(noise, np.float32), prop_decrease=1.0,
                                   stationary=False)
    return np.asarray(out, dtype=np.float32)

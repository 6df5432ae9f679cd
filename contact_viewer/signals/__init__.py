"""Signal functions on numpy arrays (seconds, Hz and samples in their docstrings).

``envelope``: frame RMS and the smoothed envelope; ``spectrogram``: the one STFT and mel
spectrogram (the viewer's, the annotate strip's and the model features'); ``resample``: soxr's
resampler; ``denoise``: spectral gating against a noise reference in numpy, noisereduce's
adaptive gating, and reading a noise reference WAV (soundfile). Arrays in, arrays out: no
bags, no segments (``tests/test_layers.py`` forbids importing ``segments``).
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.signals.denoise import DENOISE_MODES, load_noise_reference, spectral_gate
    from contact_viewer.signals.envelope import moving_average, rms, smoothed_envelope
    from contact_viewer.signals.spectrogram import (
        MelSpectrogram,
        mel_spectrogram,
        power_spectrogram,
        power_to_db,
    )
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.signals.denoise": ("DENOISE_MODES", "load_noise_reference", "spectral_gate"),
        "contact_viewer.signals.envelope": ("moving_average", "rms", "smoothed_envelope"),
        "contact_viewer.signals.spectrogram": ("MelSpectrogram", "mel_spectrogram", "power_spectrogram",
                                               "power_to_db"),
    })

__all__ = [
    "DENOISE_MODES",
    "MelSpectrogram",
    "load_noise_reference",
    "mel_spectrogram",
    "moving_average",
    "power_spectrogram",
    "power_to_db",
    "rms",
    "smoothed_envelope",
    "spectral_gate",
]

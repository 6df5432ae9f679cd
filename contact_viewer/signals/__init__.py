"""Pure signal functions on numpy arrays: mel spectrogram, denoising, resampling."""

"""Handcrafted audio features per window, normalised against each bag's own noise floor.

One STFT is computed over the whole bag (:mod:`contact_viewer.signals.spectrogram`, the
viewer's too); per-frame features are reduced to a mean and a standard deviation per window
with cumulative sums, so the cost per window is a few subtractions. Frame ``t`` is centred on
sample ``t * hop_length`` (``center=True``); a window ``[s0, s1)`` takes the frames centred
inside it (their tails reach half an FFT beyond).

Why the floor normalisation: the probe and the robot hear different stationary noise (static
and hand motion versus motors and a generator), so raw levels and spectral shapes move
between embodiments. Per bag we estimate a noise power spectrum ``N`` (the mean spectrum of
the quietest ``noise_percentile`` % of frames, or of the noise-reference recording when one
is given), subtract it (spectral subtraction), and add back a *flat* floor of the same mean
power. Windows without contact then look like white noise at 0 dB whatever the embodiment,
and contact windows keep their own spectral shape. Levels are in dB relative to the floor.

Per-frame features (each gives ``<name>_mean`` and ``<name>_std`` per window):

- ``rms_db``: 10 log10(frame power / floor power), dB.
- ``zcr``: zero-crossing rate of the floor-subtracted signal, crossings per sample, from
  its spectrum (Rice's formula, 2 sqrt(m2 / m0) / sr): a raw time-domain ZCR is dominated
  by the hum and would not transfer.
- ``centroid_khz``, ``bandwidth_khz``, ``rolloff_khz``, ``flatness``: spectral shape.
- ``band<k>_db``: fraction of the frame's power in band k, dB.
- ``mfcc<k>``: MFCCs of the log mel spectrum relative to the floor.

Optional image statistics (``image_stats``): mean R, G, B in [0, 1] and Rec. 601 brightness
of the frame at the window's centre.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.config import FeatureSettings, ModelConfig
from contact_viewer.segments.windows import Window
from contact_viewer.signals.resample import resample
from contact_viewer.signals.spectrogram import (
    SampleSource,
    mel_filterbank,
    power_blocks,
    power_frames,
    power_spectrogram,
    stft_frames,
)

FloatArray = npt.NDArray[np.float32]
FrameSource = Callable[[float], np.ndarray | None]
#: A mono signal: an array, or samples read on demand (``streams.types.MonoSamples``).
Signal = npt.NDArray[np.floating] | SampleSource

_TINY = 1e-12


def frame_feature_names(settings: FeatureSettings, sample_rate: int) -> list[str]:
    """Names of the per-frame features, in column order."""
    n_bands = len(_band_edges(settings, sample_rate)) - 1
    return (["rms_db", "zcr", "centroid_khz", "bandwidth_khz", "rolloff_khz", "flatness"]
            + [f"band{k}_db" for k in range(n_bands)]
            + [f"mfcc{k}" for k in range(settings.n_mfcc)])


def feature_names(config: ModelConfig) -> list[str]:
    """Names of the per-window features :func:`window_features` returns, in column order."""
    frame = frame_feature_names(config.features, config.sample_rate)
    names = [f"{n}_mean" for n in frame] + [f"{n}_std" for n in frame]
    if config.features.image_stats:
        names += ["image_r", "image_g", "image_b", "image_brightness"]
    return names


def _band_edges(settings: FeatureSettings, sample_rate: int) -> list[float]:
    nyquist = sample_rate / 2
    edges = [e for e in settings.band_edges_hz if e < nyquist]
    return [*edges, nyquist]


@lru_cache(maxsize=8)
def _mel_basis(sr: int, n_fft: int, n_mels: int) -> FloatArray:
    # Slaney-normalised filters have unit area, so a flat spectrum gives equal mel energies.
    return mel_filterbank(sr=sr, n_fft=n_fft, n_mels=n_mels)


def _power_stft(y: FloatArray, settings: FeatureSettings) -> FloatArray:
    return power_spectrogram(y, n_fft=settings.n_fft, hop_length=settings.hop_length)


def noise_floor(power: FloatArray, settings: FeatureSettings,
                reference_power: FloatArray | None = None) -> FloatArray:
    """Noise power spectrum, shape (F,): the reference's mean spectrum, or the quietest frames'.

    Args:
        power: the bag's power spectrogram, shape (F, T).
        reference_power: power spectrogram of a noise-only recording, shape (F, T_ref).
    """
    if reference_power is not None and reference_power.shape[1] > 0:
        floor: FloatArray = reference_power.mean(axis=1)
    elif power.shape[1] == 0:
        floor = np.zeros(power.shape[0], dtype=np.float32)
    else:
        energy = power.sum(axis=0)
        k = max(1, round(power.shape[1] * settings.noise_percentile / 100))
        quiet = np.argpartition(energy, k - 1)[:k]
        floor = power[:, quiet].mean(axis=1)
    return _positive_floor(floor, float(power.max()) if power.size else 0.0)


def _positive_floor(floor: npt.NDArray[np.floating], peak: float) -> FloatArray:
    """``floor`` kept strictly positive (at least 1e-10 of the spectrogram's ``peak``):
    digital silence would make every ratio infinite."""
    floored: FloatArray = np.maximum(floor, max(peak * 1e-10, _TINY)).astype(np.float32)
    return floored


#: STFT frames a block of :func:`frame_features` (bounds its memory on long bags).
FEATURE_BLOCK_FRAMES = 4096


def _power_columns(y: FloatArray | SampleSource, settings: FeatureSettings) -> Iterator[FloatArray]:
    """The power spectrogram of ``y`` in blocks of columns, each (F, k) C-contiguous float32:
    the columns of :func:`_power_stft`, to the bit."""
    for _, power in power_blocks(y, n_fft=settings.n_fft, hop_length=settings.hop_length,
                                 block_frames=FEATURE_BLOCK_FRAMES):
        yield np.ascontiguousarray(power.T)


#: Quiet frames whose spectra :func:`_quiet_floor` computes at a time.
FLOOR_CHUNK_FRAMES = 1024


def _quiet_floor(y: FloatArray | SampleSource, settings: FeatureSettings
                 ) -> tuple[FloatArray, FloatArray]:
    """(energy of every frame, the noise floor :func:`noise_floor` finds from the bag's
    quietest frames): the spectrogram read in blocks for the energies, then the quiet frames'
    spectra computed again :data:`FLOOR_CHUNK_FRAMES` at a time and added in
    ``np.argpartition``'s order, one after the other, as ``power[:, quiet].mean(axis=1)``
    adds them (the same bits; never all quiet columns at once)."""
    energies, peak = [], 0.0
    for power in _power_columns(y, settings):
        energies.append(power.sum(axis=0))
        peak = max(peak, float(power.max(initial=0.0)))
    energy = np.concatenate(energies) if energies else np.zeros(0, np.float32)
    n = energy.size
    n_bins = settings.n_fft // 2 + 1
    if n == 0:
        floor = np.zeros(n_bins, dtype=np.float32)
    else:
        k = max(1, round(n * settings.noise_percentile / 100))
        quiet = np.argpartition(energy, k - 1)[:k]
        total = np.zeros((0, n_bins), np.float32)  # the running sum, a row (none at first)
        for start in range(0, k, FLOOR_CHUNK_FRAMES):
            rows = power_frames(y, quiet[start:start + FLOOR_CHUNK_FRAMES],
                                n_fft=settings.n_fft, hop_length=settings.hop_length)
            total = np.vstack([total, rows]).sum(axis=0, keepdims=True)
        floor = np.true_divide(total[0], np.intp(k), out=total[0], casting="unsafe")
    return energy, _positive_floor(floor, peak)


def _resampled(y: Signal, sr: float, target: int) -> FloatArray | SampleSource:
    """``y`` at ``target`` Hz: a sample source is kept as it is when the rates agree."""
    if isinstance(y, SampleSource):
        if round(sr) == target:
            return y
        y = y.read(0, len(y))
    return resample(y, sr, target)


def _frame_feature_blocks(signal: FloatArray | SampleSource, sr: float, config: ModelConfig,
                          noise_ref: npt.NDArray[np.floating] | None) -> Iterator[FloatArray]:
    """:func:`frame_features` of ``signal`` (already at ``config.sample_rate``) in consecutive
    blocks of frames, each (k, D) float32; ``noise_ref`` at ``sr`` Hz."""
    s = config.features
    target = config.sample_rate
    ref_power = None
    if noise_ref is not None and len(noise_ref) >= s.n_fft:
        ref_power = _power_stft(resample(noise_ref, sr, target), s)
    if ref_power is not None and ref_power.shape[1] > 0:
        peak = max((float(p.max(initial=0.0)) for p in _power_columns(signal, s)), default=0.0)
        floor = _positive_floor(ref_power.mean(axis=1), peak)
    else:
        _, floor = _quiet_floor(signal, s)
    for power in _power_columns(signal, s):
        yield _block_features(power, floor, s, target)


def frame_features(
    y: Signal,
    sr: float,
    *,
    config: ModelConfig,
    noise_ref: npt.NDArray[np.floating] | None = None,
) -> FloatArray:
    """Per-frame features of a whole signal, shape (T, D) float32.

    The spectrogram is computed in blocks of :data:`FEATURE_BLOCK_FRAMES` frames (the floor
    from the quietest frames first, then the features block by block; the values are those
    of the whole spectrogram at once), so memory does not grow with the bag beyond the
    signal and the features.

    Args:
        y: mono samples, shape (n,), at ``sr`` Hz (resampled to ``config.sample_rate``), or
            a :class:`~contact_viewer.signals.spectrogram.SampleSource` of them.
        sr: sample rate of ``y`` and ``noise_ref``, Hz.
        config: the model config (its ``features`` and ``sample_rate``).
        noise_ref: a noise-only recording from the same embodiment, shape (m,), or None to
            take the floor from the bag's quietest frames.
    """
    signal = _resampled(y, sr, config.sample_rate)
    blocks = list(_frame_feature_blocks(signal, sr, config, noise_ref))
    feats = np.concatenate(blocks, axis=0) if blocks else np.zeros((0, 0), np.float32)
    return np.ascontiguousarray(feats, dtype=np.float32)


def _running_sums_at(blocks: Iterator[FloatArray], at: npt.NDArray[np.int64], width: int
                     ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Sums of the first ``i`` frames and of their squares, float64, for each ``i`` in ``at``
    (sorted, unique, frame counts): the rows ``at`` of ``cumsum(frames, dtype=float64)`` and
    of the squares' (zero row first), to the bit (each block's cumulative sum starts from
    the previous total, the same additions in the same order), never over all frames."""
    s1 = np.zeros((at.size, width))
    s2 = np.zeros((at.size, width))
    carry1, carry2 = np.zeros((1, width)), np.zeros((1, width))
    done = 0  # frames summed so far
    for block in blocks:
        k = block.shape[0]
        c1 = np.cumsum(np.vstack([carry1, block.astype(np.float64)]), axis=0)
        c2 = np.cumsum(np.vstack([carry2, np.square(block, dtype=np.float64)]), axis=0)
        lo, hi = np.searchsorted(at, [done + 1, done + k + 1])
        s1[lo:hi] = c1[at[lo:hi] - done]
        s2[lo:hi] = c2[at[lo:hi] - done]
        carry1, carry2 = c1[-1:], c2[-1:]
        done += k
    return s1, s2


def _block_features(power: FloatArray, floor: FloatArray, s: FeatureSettings, target: int
                    ) -> FloatArray:
    """Features of a block of spectrogram columns (F, k) against the bag's floor: (k, D)."""
    n_bins = power.shape[0]
    freqs = np.linspace(0.0, target / 2, n_bins, dtype=np.float32)

    floor_mean = float(floor.mean())
    raw_energy = power.sum(axis=0)
    rms_db = 10 * np.log10((raw_energy + _TINY) / (floor.sum() + _TINY))
    if s.subtract_floor:
        # Spectral gating: a bin counts only when clearly above the floor. Noise power per
        # bin and frame is exponentially distributed, so plain subtraction would leave half
        # the noise bins positive and the residual would carry the noise's colour.
        clean = np.where(power > s.gate_ratio * floor[:, None], power - floor[:, None], 0.0)
    else:
        clean = power.copy()
    # The flat floor: without contact the spectrum is then white whatever the noise colour.
    reg = clean + floor_mean
    total = reg.sum(axis=0)
    pdf = reg / total
    centroid = freqs @ pdf
    bandwidth = np.sqrt(np.maximum(((freqs[:, None] - centroid[None, :]) ** 2 * pdf).sum(0), 0))
    cdf = np.cumsum(pdf, axis=0)
    rolloff = freqs[np.minimum((cdf < s.rolloff).sum(axis=0), n_bins - 1)]
    flatness = np.exp(np.log(reg).mean(axis=0)) / reg.mean(axis=0)
    m2 = (freqs[:, None] ** 2 * clean).sum(axis=0)
    m0 = clean.sum(axis=0)
    zcr = 2 * np.sqrt(m2 / np.maximum(m0, _TINY)) / target * (m0 > 0)

    edges = _band_edges(s, target)
    bin_of = np.searchsorted(np.asarray(edges[1:-1]), freqs, side="right")
    membership = (bin_of[None, :] == np.arange(len(edges) - 1)[:, None]).astype(np.float32)
    band = membership @ reg
    band_db = 10 * np.log10(band / total)

    import scipy.fft

    mel = _mel_basis(target, s.n_fft, s.n_mels) @ reg
    log_mel = np.log10(mel / max(floor_mean, _TINY))
    mfcc = scipy.fft.dct(log_mel, axis=0, type=2, norm="ortho")[: s.n_mfcc]

    feats = np.vstack([rms_db, zcr, centroid / 1000, bandwidth / 1000, rolloff / 1000,
                       flatness, band_db, mfcc]).T
    return feats


def _image_stats(frame: np.ndarray) -> FloatArray:
    img = np.asarray(frame)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    rgb = img[:, :, :3].reshape(-1, 3).astype(np.float32)
    if img.dtype == np.uint8:
        rgb /= 255.0
    elif img.dtype == np.uint16:
        rgb /= 65535.0
    mean = rgb.mean(axis=0)
    brightness = 0.299 * mean[0] + 0.587 * mean[1] + 0.114 * mean[2]
    return np.array([*mean, brightness], dtype=np.float32)


def window_features(
    y: Signal,
    sr: float,
    windows: Sequence[Window],
    *,
    config: ModelConfig,
    noise_ref: npt.NDArray[np.floating] | None = None,
    frame_at: FrameSource | None = None,
) -> FloatArray:
    """Features of every window, shape (len(windows), len(feature_names(config))) float32.

    Args:
        y: the whole bag's mono audio, shape (n,), at ``sr`` Hz, or a
            :class:`~contact_viewer.signals.spectrogram.SampleSource` of it (read in blocks:
            the whole bag is never held as float32).
        sr: sample rate of ``y`` and ``noise_ref``, Hz.
        windows: the windows, seconds from ``y``'s first sample.
        config: model config.
        noise_ref: noise-only recording of the same embodiment, shape (m,), or None.
        frame_at: camera frame at a time in seconds (H, W, 3 uint8 RGB or None); needed only
            with ``image_stats``.

    Raises:
        ModelError: ``image_stats`` is on and there is no camera frame for some window.
    """
    s = config.features
    d = 2 * len(frame_feature_names(s, config.sample_rate))
    n_img = 4 if s.image_stats else 0
    if not windows:
        return np.zeros((0, d + n_img), dtype=np.float32)
    hop_s = s.hop_length / config.sample_rate
    signal = _resampled(y, sr, config.sample_rate)
    n_frames = stft_frames(len(signal), n_fft=s.n_fft, hop_length=s.hop_length)
    starts = np.array([w.start_s for w in windows])
    ends = np.array([w.end_s for w in windows])
    # Frames centred in [start, end): indices ceil(start / hop) .. ceil(end / hop) - 1.
    a = np.clip(np.ceil(starts / hop_s - 1e-6).astype(np.int64), 0, n_frames)
    b = np.clip(np.ceil(ends / hop_s - 1e-6).astype(np.int64), 0, n_frames)
    b = np.maximum(b, np.minimum(a + 1, n_frames))
    if np.any(b <= a):
        raise ModelError(f"a window ends beyond the audio ({n_frames * hop_s:.3f} s)")
    # Running sums of the features and their squares in float64, kept only at the windows'
    # edges (the same additions as cumsum over all frames; the frames are never held).
    at = np.unique(np.concatenate([a, b]))
    blocks = _frame_feature_blocks(signal, sr, config, noise_ref)
    s1, s2 = _running_sums_at(blocks, at, d // 2)
    ia, ib = np.searchsorted(at, a), np.searchsorted(at, b)
    count = (b - a)[:, None].astype(np.float64)
    mean = (s1[ib] - s1[ia]) / count
    std = np.sqrt(np.maximum((s2[ib] - s2[ia]) / count - mean**2, 0.0))
    out = np.hstack([mean, std]).astype(np.float32)
    if s.image_stats:
        if frame_at is None:
            raise ModelError("this model uses image statistics (features.image_stats) but the "
                             "bag has no camera frames")
        stats = []
        for w in windows:
            frame = frame_at(w.center_s)
            if frame is None:
                raise ModelError(f"no camera frame for the window centred {w.center_s:.2f} s "
                                 "after the audio's first sample; this model uses image "
                                 "statistics (features.image_stats)")
            stats.append(_image_stats(frame))
        out = np.hstack([out, np.vstack(stats)])
    return out

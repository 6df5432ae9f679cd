"""The paper's training augmentation: pitch / frequency scaling, added noise at several
levels, recorded motor noise injected into probe windows, plus the authors' gain, clipping,
polarity, time stretch and image rotation. Training windows only; pure numpy (resampling
through ``signals.resample``), seeded with a ``numpy.random.Generator``.

An augmented copy of a bag is made in two steps:

1. **Per copy** (what a different recording of the same contacts would change throughout):
   a gain (``gain_db``), the polarity, a recorded motor noise (one of the noise WAVs, from a
   random offset, looped, at its recorded level times ``motor_gain_db``) and broadband
   Gaussian noise at one of ``noise_snr_db`` (dB below the bag's RMS) are applied to the
   whole bag; the bag's noise reference gets the same motor noise, so a model that
   normalises against it sees the noise the copy has.
2. **Per window**: each labelled window is cut from that audio with a frequency scaling
   (``pitch_semitones``: the window's spectrum moved by a factor 2**(s/12) by resampling a
   correspondingly longer or shorter stretch around it, its length kept), a time stretch
   (``stretch``: a phase vocoder, pitch kept) and, sometimes, clipping; the windows are laid
   end to end as the copy's audio, each keeping its truth; its camera frame (the original
   window's) is rotated by up to ``rotate_deg``.

Every random draw comes from ``numpy.random.default_rng([seed, copy, crc32(bag_id)])``: the
same settings, seed and bag give the same copy in any order of bags.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ConfigError, check_parameters
from contact_viewer.fsio import file_digest
from contact_viewer.model.base import FrameSource
from contact_viewer.segments.windows import Window

FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True)
class AugmentSettings:
    """What the augmentation draws from (ranges are symmetric unless said otherwise).

    Attributes:
        copies: augmented copies of each training bag (the originals are kept), >= 1.
        pitch_semitones: frequency scaling, up to this many semitones up or down (0: off).
        stretch: time-stretch factor drawn in [1 - stretch, 1 + stretch], in [0, 0.5).
        gain_db: gain of a copy, up to this many dB up or down.
        polarity_p: probability that a copy is inverted.
        clip_p: probability that a window is hard-clipped, at 30-80 % of its peak.
        noise_snr_db: levels of added Gaussian noise, dB below the bag's RMS; a copy takes
            one of them or none (each equally likely). Empty: off.
        noise: recorded motor-noise WAVs (any rate; mixed to mono, resampled); a copy takes
            one at random with probability ``motor_p``.
        motor_p: probability that a copy gets motor noise (when ``noise`` is given).
        motor_gain_db: (low, high) dB applied to the recorded motor noise's own level.
        rotate_deg: image rotation, up to this many degrees either way (0: off).
    """

    copies: int = 2
    pitch_semitones: float = 2.0
    stretch: float = 0.1
    gain_db: float = 6.0
    polarity_p: float = 0.5
    clip_p: float = 0.1
    noise_snr_db: tuple[float, ...] = (30.0, 20.0, 10.0)
    noise: tuple[Path, ...] = ()
    motor_p: float = 0.8
    motor_gain_db: tuple[float, float] = (-6.0, 3.0)
    rotate_deg: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", tuple(Path(p) for p in self.noise))
        object.__setattr__(self, "noise_snr_db", tuple(float(v) for v in self.noise_snr_db))
        check_parameters([
            ("copies", self.copies, self.copies >= 1, ">= 1"),
            ("pitch_semitones", self.pitch_semitones, 0 <= self.pitch_semitones <= 12,
             "in [0, 12]"),
            ("stretch", self.stretch, 0 <= self.stretch < 0.5, "in [0, 0.5)"),
            ("gain_db", self.gain_db, 0 <= self.gain_db <= 40, "in [0, 40]"),
            ("polarity_p", self.polarity_p, 0 <= self.polarity_p <= 1, "in [0, 1]"),
            ("clip_p", self.clip_p, 0 <= self.clip_p <= 1, "in [0, 1]"),
            ("motor_p", self.motor_p, 0 <= self.motor_p <= 1, "in [0, 1]"),
            ("motor_gain_db", self.motor_gain_db,
             len(self.motor_gain_db) == 2 and self.motor_gain_db[0] <= self.motor_gain_db[1],
             "(low, high) with low <= high"),
            ("rotate_deg", self.rotate_deg, 0 <= self.rotate_deg <= 180, "in [0, 180]"),
        ])

    def to_dict(self) -> dict[str, Any]:
        """The settings as ``training.json`` records them (noise WAVs by path and hash)."""
        d = asdict(self)
        d["noise"] = [{"path": str(p), "blake2b": h}
                      for p, h in zip(self.noise, noise_digests(self.noise), strict=True)]
        d["noise_snr_db"] = list(self.noise_snr_db)
        d["motor_gain_db"] = list(self.motor_gain_db)
        return d


def noise_digests(paths: Sequence[Path]) -> list[str]:
    """BLAKE2b (16 bytes, hex: :func:`~contact_viewer.fsio.file_digest`) of each noise WAV's
    bytes; raises ConfigError naming a file that cannot be read."""
    return [file_digest(p, what="augmentation noise", error=ConfigError) for p in paths]


def check_noise_files(paths: Sequence[Path]) -> None:
    """Refuse (ConfigError naming the file) a motor-noise WAV that is missing or not audio,
    before any bag is read."""
    import soundfile

    for p in paths:
        try:
            info = soundfile.info(str(p))
        except (OSError, RuntimeError) as err:
            raise ConfigError(f"augmentation noise cannot be read: {err}", path=p) from err
        if info.frames == 0:
            raise ConfigError("augmentation noise is empty", path=p)


def augment_identity(settings: AugmentSettings, seed: int, copy: int, bag_id: str
                     ) -> dict[str, Any]:
    """What makes one augmented copy what it is (part of its embedding cache key): the
    ranges, the noise WAVs by content (BLAKE2b, not path: workers may mount them elsewhere),
    the seed, the copy and the bag id its draws are seeded with (:func:`rng_for`)."""
    ranges = {**settings.to_dict(), "noise": noise_digests(settings.noise)}
    return {"augment": ranges, "seed": seed, "copy": copy, "augment_bag_id": bag_id}


def load_noises(settings: AugmentSettings, sr: float) -> list[FloatArray]:
    """The motor-noise WAVs as mono float32 at ``sr`` Hz (ConfigError naming a bad file)."""
    from contact_viewer.signals.denoise import load_noise_reference

    return [load_noise_reference(p, round(sr)) for p in settings.noise]


def rng_for(seed: int, copy: int, bag_id: str) -> np.random.Generator:
    """The generator of one copy of one bag (independent of the order of bags)."""
    return np.random.default_rng([seed, copy, zlib.crc32(bag_id.encode())])


def _rms(y: npt.NDArray[np.floating]) -> float:
    return float(np.sqrt(np.mean(np.square(y, dtype=np.float64)))) if y.size else 0.0


def looped(noise: FloatArray, n: int, offset: int) -> FloatArray:
    """``n`` samples of ``noise`` from ``offset``, looping back to its start as needed."""
    idx = (offset + np.arange(n)) % len(noise)
    return np.asarray(noise[idx], dtype=np.float32)


def phase_vocoder(y: FloatArray, rate: float, n_fft: int = 512, hop: int = 128) -> FloatArray:
    """Time-stretch ``y`` by ``rate`` (> 1: shorter), pitch kept: a phase vocoder on a Hann
    STFT (``n_fft``, ``hop`` samples), resynthesised by weighted overlap-add. Returns
    about ``len(y) / rate`` samples."""
    if abs(rate - 1.0) < 1e-9 or len(y) < n_fft:
        return np.asarray(y, dtype=np.float32)
    win = np.hanning(n_fft + 1)[:-1]
    pad = np.pad(np.asarray(y, dtype=np.float64), (n_fft // 2, n_fft // 2))
    n_frames = 1 + (len(pad) - n_fft) // hop
    frames = np.lib.stride_tricks.sliding_window_view(pad, n_fft)[::hop][:n_frames]
    spec = np.fft.rfft(frames * win, axis=1)
    steps = np.arange(0, n_frames - 1, rate)
    expected = 2 * np.pi * hop * np.arange(spec.shape[1]) / n_fft
    phase = np.angle(spec[0])
    out_frames = []
    for t in steps:
        i = int(t)
        frac = t - i
        mag = (1 - frac) * np.abs(spec[i]) + frac * np.abs(spec[i + 1])
        out_frames.append(np.fft.irfft(mag * np.exp(1j * phase), n=n_fft) * win)
        delta = np.angle(spec[i + 1]) - np.angle(spec[i]) - expected
        delta -= 2 * np.pi * np.round(delta / (2 * np.pi))
        phase = phase + expected + delta
    n_out = hop * (len(out_frames) - 1) + n_fft
    out = np.zeros(n_out)
    norm = np.zeros(n_out)
    for k, fr in enumerate(out_frames):
        out[k * hop:k * hop + n_fft] += fr
        norm[k * hop:k * hop + n_fft] += win**2
    out /= np.maximum(norm, 1e-8)
    trimmed = out[n_fft // 2:n_out - n_fft // 2]
    return np.asarray(trimmed, dtype=np.float32)


def _fit_length(y: FloatArray, n: int) -> FloatArray:
    """``y`` cut (centred) or edge-padded to exactly ``n`` samples."""
    if len(y) >= n:
        lo = (len(y) - n) // 2
        return np.asarray(y[lo:lo + n], dtype=np.float32)
    short = n - len(y)
    return np.pad(y, (short // 2, short - short // 2), mode="edge").astype(np.float32)


def cut_window(audio: FloatArray, sr: float, window: Window, factor: float, rate: float
               ) -> FloatArray:
    """One window of ``audio`` with its frequencies scaled by ``factor`` and its time by
    ``rate`` (the stretch), exactly ``round(window_s * sr)`` samples.

    The source stretch is ``factor * rate`` times the window's length, centred on the
    window (moved inside the audio at its ends): resampling it by ``factor`` scales every
    frequency by ``factor``; the phase vocoder then brings it to the window's length.
    """
    from contact_viewer.signals.resample import resample

    lo, hi = window.sample_range(sr)
    n = hi - lo
    n_src = min(len(audio), max(8, round(n * factor * rate)))
    start = min(max(0, (lo + hi) // 2 - n_src // 2), len(audio) - n_src)
    src = np.asarray(audio[start:start + n_src], dtype=np.float32)
    if abs(factor - 1.0) > 1e-9:
        src = resample(src, sr * factor, sr)  # n_src / factor samples: pitch times factor
    return _fit_length(phase_vocoder(src, len(src) / n), n)


def rotate_frame(frame: np.ndarray, degrees: float) -> np.ndarray:
    """``frame`` (H, W[, C], rows top to bottom) rotated by ``degrees`` about its centre,
    counter-clockwise as displayed; same shape and dtype (bilinear; corners filled with the
    nearest edge)."""
    if abs(degrees) < 1e-9:
        return frame
    from scipy.ndimage import rotate

    out = rotate(frame.astype(np.float32), degrees, axes=(1, 0), reshape=False, order=1,
                 mode="nearest")
    if np.issubdtype(frame.dtype, np.integer):
        info = np.iinfo(frame.dtype)
        out = np.clip(np.rint(out), info.min, info.max)
    return np.asarray(out, dtype=frame.dtype)


@dataclass(frozen=True)
class AugmentedBag:
    """One augmented copy of a bag's labelled windows.

    Attributes:
        audio: the windows end to end, shape (len(windows) * window samples,), at the bag's
            rate.
        windows: one per input window, back to back from 0 s, each with its truth.
        noise_ref: the bag's noise reference with the copy's motor noise and gain, or None.
        frame_at: the original window's frame, rotated, at a new window's centre (or None).
        draws: what was drawn for the copy (gain_db, polarity, motor noise, noise level).
    """

    audio: FloatArray
    windows: list[Window]
    noise_ref: FloatArray | None
    frame_at: FrameSource | None
    draws: Mapping[str, Any]


def augment_bag(audio: npt.NDArray[np.floating], sr: float, windows: Sequence[Window],
                settings: AugmentSettings, rng: np.random.Generator, *,
                noises: Sequence[FloatArray] = (),
                noise_ref: npt.NDArray[np.floating] | None = None,
                frame_at: FrameSource | None = None) -> AugmentedBag:
    """One augmented copy of ``windows`` of a bag (see the module docstring).

    Args:
        audio: the bag's mono audio, shape (n,), full scale.
        sr: its rate, Hz (also the rate of ``noises`` and ``noise_ref``).
        windows: the windows to augment (all of the same length), with their truth.
        settings: the ranges.
        rng: the copy's generator (:func:`rng_for`).
        noises: the motor-noise recordings (:func:`load_noises`).
        noise_ref: the bag's noise reference, or None.
        frame_at: the bag's camera frames, or None.
    """
    y = np.asarray(audio, dtype=np.float32)
    s = settings
    gain = float(10 ** (rng.uniform(-s.gain_db, s.gain_db) / 20))
    sign = -1.0 if rng.random() < s.polarity_p else 1.0
    draws: dict[str, Any] = {"gain_db": 20 * np.log10(gain), "polarity": int(sign)}
    added = np.zeros_like(y)
    ref_added = None if noise_ref is None else np.zeros(len(noise_ref), np.float32)
    if noises and rng.random() < s.motor_p:
        k = int(rng.integers(len(noises)))
        motor_gain = float(10 ** (rng.uniform(*s.motor_gain_db) / 20))
        noise = noises[k]
        added += motor_gain * looped(noise, len(y), int(rng.integers(len(noise))))
        if ref_added is not None:
            ref_added += motor_gain * looped(noise, len(ref_added), int(rng.integers(len(noise))))
        draws |= {"motor": k, "motor_gain_db": 20 * np.log10(motor_gain)}
    if s.noise_snr_db:
        level = int(rng.integers(len(s.noise_snr_db) + 1))
        if level < len(s.noise_snr_db):
            sigma = _rms(y) * 10 ** (-s.noise_snr_db[level] / 20)
            added += rng.normal(0.0, sigma, len(y)).astype(np.float32)
            if ref_added is not None:
                ref_added += rng.normal(0.0, sigma, len(ref_added)).astype(np.float32)
            draws["noise_snr_db"] = s.noise_snr_db[level]
    y = sign * gain * (y + added)
    ref = None if noise_ref is None or ref_added is None else \
        np.asarray(sign * gain * (np.asarray(noise_ref, np.float32) + ref_added), np.float32)

    clips: list[FloatArray] = []
    out_windows: list[Window] = []
    angles: list[float] = []
    centres: list[float] = []
    for k, w in enumerate(windows):
        factor = 2 ** (rng.uniform(-s.pitch_semitones, s.pitch_semitones) / 12)
        rate = 1 + rng.uniform(-s.stretch, s.stretch)
        clip = cut_window(y, sr, w, factor, rate)
        if rng.random() < s.clip_p:
            ceiling = float(np.max(np.abs(clip))) * rng.uniform(0.3, 0.8)
            clip = np.clip(clip, -ceiling, ceiling)
        clips.append(clip)
        angles.append(float(rng.uniform(-s.rotate_deg, s.rotate_deg)))
        centres.append(w.center_s)
        length = len(clip) / sr
        t0 = k * length
        out_windows.append(Window(index=k, start_s=t0, end_s=t0 + (w.end_s - w.start_s),
                                  center_s=t0 + (w.end_s - w.start_s) / 2, truth=w.truth,
                                  segment=w.segment))
    new_audio = np.concatenate(clips) if clips else np.zeros(0, np.float32)
    rotated = None if frame_at is None else _rotated_frames(frame_at, out_windows, centres,
                                                            angles)
    return AugmentedBag(new_audio.astype(np.float32), out_windows, ref, rotated, draws)


def _rotated_frames(frame_at: FrameSource, windows: Sequence[Window], centres: Sequence[float],
                    angles: Sequence[float]) -> FrameSource:
    """frame_at for the copy: a new window's centre -> its original frame, rotated."""
    length = windows[0].end_s - windows[0].start_s if windows else 1.0

    def at(t: float) -> np.ndarray | None:
        k = min(max(int(t // length), 0), len(windows) - 1)
        frame = frame_at(centres[k])
        return None if frame is None else rotate_frame(frame, angles[k])
    return at


def augment_copies(bag_id: str, audio: npt.NDArray[np.floating], sr: float,
                   windows: Sequence[Window], settings: AugmentSettings, seed: int, *,
                   classes: Sequence[str], noises: Sequence[FloatArray] = (),
                   noise_ref: npt.NDArray[np.floating] | None = None,
                   frame_at: FrameSource | None = None) -> list[tuple[str, AugmentedBag]]:
    """``settings.copies`` augmented copies of a training bag's windows labelled with one
    of ``classes``, each as (``BAG_ID#augK``, copy); none when no window is labelled."""
    keep = [w for w in windows if w.truth is not None and w.truth in classes]
    if not keep:
        return []
    return [(f"{bag_id}#aug{k}",
             augment_bag(audio, sr, keep, settings, rng_for(seed, k, bag_id), noises=noises,
                         noise_ref=noise_ref, frame_at=frame_at))
            for k in range(1, settings.copies + 1)]

"""Synthetic contact-microphone sounds: embodiment noise and per-class contact timbres.

Everything is pure numpy: each function takes a length in samples, a sample rate in Hz and a
``numpy.random.Generator`` and returns a float32 mono signal in full scale [-1, 1]. The same
inputs (and generator state) always give the same output.

Levels are chosen so that a contact is well above the noise (sustained contact RMS about
0.2, probe noise RMS about 0.004, robot noise RMS about 0.015, i.e. at least 13x), and the
contact envelope starts and stops within about 10 ms, so an RMS-envelope segmenter finds
boundaries within ~20 ms of the planted times.
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np
import numpy.typing as npt

__all__ = [
    "CONTACT_RMS",
    "NOISE_RMS",
    "background_noise",
    "contact_envelope",
    "contact_sound",
    "planted_signal",
]

Embodiment = Literal["probe", "robot"]
FloatArray = npt.NDArray[np.float32]

#: Approximate RMS (full scale) of each embodiment's background noise.
NOISE_RMS: Final[dict[str, float]] = {"probe": 0.004, "robot": 0.015}

#: RMS (full scale) of each class's contact texture at the envelope's full level.
CONTACT_RMS: Final[dict[str, float]] = {"leaf": 0.2, "twig": 0.2, "trunk": 0.24}

_ATTACK_S: Final = 0.006
_RELEASE_S: Final = 0.010


def _check(n: int, sr: int) -> None:
    if n < 0:
        msg = f"n={n} must be a non-negative number of samples"
        raise ValueError(msg)
    if sr <= 0:
        msg = f"sr={sr} must be a positive sample rate in Hz"
        raise ValueError(msg)


def _fast_len(n: int) -> int:
    """Smallest 2^a 3^b 5^c >= n (an FFT size numpy transforms quickly)."""
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            size = p35
            while size < n:
                size *= 2
            best = min(best, size)
            p35 *= 3
        p5 *= 5
    return best


def _unit_rms(y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    rms = float(np.sqrt(np.mean(y * y))) if y.size else 0.0
    return y / rms if rms > 0 else y


def _band_gain(
    f: npt.NDArray[np.float64], lo: float, hi: float, *, edge_oct: float = 0.35
) -> npt.NDArray[np.float64]:
    """Band-pass gain with smooth (raised-cosine in log frequency) edges; lo, hi in Hz."""
    logf = np.log2(np.maximum(f, 1.0))
    up = np.clip((logf - np.log2(lo)) / edge_oct + 0.5, 0.0, 1.0)
    down = np.clip((np.log2(hi) - logf) / edge_oct + 0.5, 0.0, 1.0)
    gain: npt.NDArray[np.float64] = (0.5 - 0.5 * np.cos(np.pi * up)) * (0.5 - 0.5 * np.cos(np.pi * down))
    return gain


def _shaped_noise(
    n: int,
    sr: int,
    rng: np.random.Generator,
    lo: float,
    hi: float,
    *,
    tilt_db_per_oct: float = 0.0,
) -> npt.NDArray[np.float64]:
    """Gaussian noise band-limited to [lo, hi] Hz (clipped below Nyquist), unit RMS."""
    if n == 0:
        return np.zeros(0)
    hi = min(hi, 0.45 * sr)
    lo = min(lo, 0.5 * hi)
    # White Gaussian noise has an i.i.d. complex Gaussian spectrum: draw it directly.
    size = _fast_len(n)
    m = size // 2 + 1
    spec = rng.standard_normal(m) + 1j * rng.standard_normal(m)
    f = np.asarray(np.fft.rfftfreq(size, 1.0 / sr), dtype=np.float64)
    gain = _band_gain(f, lo, hi)
    if tilt_db_per_oct:
        gain = gain * (np.maximum(f, lo) / lo) ** (tilt_db_per_oct / 6.02)
    return _unit_rms(np.fft.irfft(spec * gain, size)[:n])


def _event_train(
    n: int,
    sr: int,
    rng: np.random.Generator,
    *,
    rate_hz: float,
    kernel: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Poisson impulses (rate in events per second, lognormal amplitudes) convolved with kernel."""
    if n == 0:
        return np.zeros(0)
    count = int(rng.poisson(rate_hz * n / sr))
    train = np.zeros(n)
    if count:
        idx = rng.integers(0, n, size=count)
        np.add.at(train, idx, rng.lognormal(0.0, 0.5, size=count))
    size = _fast_len(n + kernel.size)
    out = np.fft.irfft(np.fft.rfft(train, size) * np.fft.rfft(kernel, size), size)
    return out[:n]


def _decaying_tone(sr: int, f0: float, tau_s: float, rng: np.random.Generator) -> np.ndarray:
    """A resonance at f0 Hz decaying with time constant tau_s seconds (about 6 tau long)."""
    t = np.arange(max(1, int(6 * tau_s * sr))) / sr
    f0 = min(f0, 0.45 * sr)
    return np.exp(-t / tau_s) * np.sin(2 * np.pi * f0 * t + rng.uniform(0, 2 * np.pi))


def background_noise(
    n: int,
    sr: int,
    *,
    embodiment: Embodiment,
    rng: np.random.Generator,
    hum_gain: float = 1.0,
) -> FloatArray:
    """Background noise of a recording without contact.

    Args:
        n: length in samples.
        sr: sample rate in Hz.
        embodiment: ``"probe"`` (hand-held probe: low hiss plus 50 Hz mains hum) or
            ``"robot"`` (motor whine harmonics around 180 Hz to 2 kHz, generator rumble
            below ~120 Hz and a louder hiss).
        rng: random generator.
        hum_gain: amplitude factor of the steady tonal part only (the probe's mains hum,
            the robot's motor whine); 1 gives the nominal mix. The same generator state
            gives the same hiss and rumble whatever the gain.

    Returns:
        float32 array of shape (n,), RMS about :data:`NOISE_RMS` [embodiment] at
        ``hum_gain=1``.
    """
    _check(n, sr)
    t = np.arange(n) / sr
    if embodiment == "probe":
        hiss = _shaped_noise(n, sr, rng, 200.0, 10_000.0, tilt_db_per_oct=-1.5)
        hum = sum(
            a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
            for f, a in ((50.0, 1.0), (100.0, 0.35), (150.0, 0.5), (250.0, 0.15))
        )
        y = 0.0025 * hiss + 0.0035 * hum_gain * _unit_rms(np.asarray(hum, dtype=np.float64))
    elif embodiment == "robot":
        hiss = _shaped_noise(n, sr, rng, 100.0, 12_000.0)
        rumble = _shaped_noise(n, sr, rng, 20.0, 120.0)
        # Motor whine: harmonics of a slowly wobbling fundamental (Hz).
        f0 = 180.0 * (1.0 + 0.01 * np.sin(2 * np.pi * 0.3 * t + rng.uniform(0, 2 * np.pi)))
        # One period of the harmonic waveform as a table, read at the wobbling phase.
        table_size = 4096
        theta = 2 * np.pi * np.arange(table_size) / table_size
        table = np.zeros(table_size)
        for k in range(1, 12):
            table += np.sin(k * theta + rng.uniform(0, 2 * np.pi)) / k
        cycles = np.cumsum(f0) / sr
        whine = table[((cycles - np.floor(cycles)) * table_size).astype(np.intp) % table_size]
        y = 0.006 * hiss + 0.009 * rumble + 0.009 * hum_gain * _unit_rms(whine)
    else:
        msg = f"embodiment={embodiment!r} must be 'probe' or 'robot'"
        raise ValueError(msg)
    return np.asarray(y, dtype=np.float32)


def contact_envelope(n: int, sr: int, rng: np.random.Generator) -> FloatArray:
    """Amplitude envelope of one contact, shape (n,), values in [0, 1].

    A crisp onset (6 ms raised-cosine attack to 0.75), a smooth push-in to 1.0 over the first
    quarter (at most 0.4 s), a slow wobble while pressed, a smooth pull-out back to 0.75 and
    a crisp 10 ms release ending exactly at sample n.
    """
    _check(n, sr)
    if n == 0:
        return np.zeros(0, dtype=np.float32)
    t = np.arange(n) / sr
    dur = n / sr
    push = min(0.25 * dur, 0.4)
    level = np.full(n, 1.0)
    if push > 0:
        rise = np.clip(t / push, 0.0, 1.0)
        fall = np.clip((dur - t) / push, 0.0, 1.0)
        smooth = (0.5 - 0.5 * np.cos(np.pi * rise)) * (0.5 - 0.5 * np.cos(np.pi * fall))
        level = 0.75 + 0.25 * smooth
    level *= 1.0 + 0.08 * np.sin(2 * np.pi * rng.uniform(0.8, 1.8) * t + rng.uniform(0, 6.3))
    attack = np.clip(t / _ATTACK_S, 0.0, 1.0)
    release = np.clip((dur - t) / _RELEASE_S, 0.0, 1.0)
    gate = (0.5 - 0.5 * np.cos(np.pi * attack)) * (0.5 - 0.5 * np.cos(np.pi * release))
    return np.asarray(np.clip(level * gate, 0.0, 1.0), dtype=np.float32)


def _leaf(n: int, sr: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """Rustling: high-band noise with fast random flutter plus bright crackle bursts."""
    rustle = _shaped_noise(n, sr, rng, 2500.0, 10_000.0)
    flutter_n = max(2, int(n / sr * 25) + 2)
    flutter = np.interp(
        np.arange(n), np.linspace(0, n, flutter_n), rng.uniform(0.6, 1.4, flutter_n)
    )
    crackle_kernel = _unit_rms(
        _shaped_noise(max(8, int(0.004 * sr)), sr, rng, 4000.0, 12_000.0)
        * np.exp(-np.arange(max(8, int(0.004 * sr))) / (0.0012 * sr))
    )
    crackle = _event_train(n, sr, rng, rate_hz=70.0, kernel=crackle_kernel)
    return _unit_rms(rustle * flutter) + 0.8 * _unit_rms(crackle)


def _twig(n: int, sr: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """Scraping in a mid-high band plus sharp resonant clicks and snaps."""
    scrape = _shaped_noise(n, sr, rng, 700.0, 3500.0)
    scrape_mod = 1.0 + 0.3 * np.sin(2 * np.pi * rng.uniform(6, 12) * np.arange(n) / sr)
    clicks = sum(
        _event_train(n, sr, rng, rate_hz=5.0, kernel=_decaying_tone(sr, f0, 0.0025, rng))
        for f0 in (1800.0, 2600.0, 3900.0)
    )
    return _unit_rms(scrape * scrape_mod) + 1.3 * _unit_rms(np.asarray(clicks))


def _trunk(n: int, sr: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
    """Low thumps, rough bark friction and a strong low end."""
    low = _shaped_noise(n, sr, rng, 40.0, 250.0)
    friction = _shaped_noise(n, sr, rng, 150.0, 900.0, tilt_db_per_oct=-3.0)
    thumps = sum(
        _event_train(n, sr, rng, rate_hz=1.5, kernel=_decaying_tone(sr, f0, 0.06, rng))
        for f0 in (70.0, 110.0)
    )
    return 1.0 * low + 0.6 * friction + 0.9 * _unit_rms(np.asarray(thumps))


_TEXTURES: Final = {"leaf": _leaf, "twig": _twig, "trunk": _trunk}


def contact_sound(label: str, n: int, sr: int, rng: np.random.Generator) -> FloatArray:
    """The sound of one contact of class ``label``, with its envelope, exactly n samples long.

    Args:
        label: ``"leaf"`` (rustling, broadband high-frequency crackle), ``"twig"`` (sharp
            clicks and snaps over a 0.7-3.5 kHz scrape) or ``"trunk"`` (thumps around
            70-110 Hz, bark friction below 1 kHz, strong low end).
        n: length in samples; the sound starts at sample 0 and ends at sample n.
        sr: sample rate in Hz.
        rng: random generator.

    Returns:
        float32 array of shape (n,), sustained RMS about :data:`CONTACT_RMS` [label], peaks
        soft-limited below 0.95.
    """
    _check(n, sr)
    try:
        texture = _TEXTURES[label]
    except KeyError as err:
        msg = f"label={label!r} must be one of {sorted(_TEXTURES)}"
        raise ValueError(msg) from err
    if n == 0:
        return np.zeros(0, dtype=np.float32)
    y = CONTACT_RMS[label] * _unit_rms(texture(n, sr, rng))
    y = y * contact_envelope(n, sr, rng)
    y = 0.95 * np.tanh(y / 0.95)
    return np.asarray(y, dtype=np.float32)


def planted_signal(
    label: str,
    contacts_s: tuple[tuple[float, float], ...],
    duration_s: float,
    sr: int,
    *,
    rng: np.random.Generator,
    embodiment: Embodiment = "probe",
    snr_db: float | None = None,
    hum_gain: float = 1.0,
) -> FloatArray:
    """A mono recording: steady background noise with contacts planted at known times.

    Args:
        label: class of the contacts (``"leaf"``, ``"twig"``, ``"trunk"``); ignored when
            ``contacts_s`` is empty (ambient noise alone).
        contacts_s: planted contacts, (start, end) seconds from the first sample; contact
            ``(s, e)`` occupies samples ``round(s * sr)`` up to ``round(e * sr)``.
        duration_s: length, seconds.
        sr: sample rate, Hz.
        rng: random generator.
        embodiment: which :func:`background_noise`.
        snr_db: contact level above the noise floor, dB: ``20 log10(contact RMS / noise
            RMS)`` with the contact's sustained RMS (full envelope) and the RMS of the
            generated noise. None keeps the nominal :data:`CONTACT_RMS` level.
        hum_gain: see :func:`background_noise`.

    Returns:
        float32 array of shape (round(duration_s * sr),), not clipped.
    """
    _check(round(duration_s * sr), sr)
    n = round(duration_s * sr)
    noise = background_noise(n, sr, embodiment=embodiment, rng=rng, hum_gain=hum_gain)
    y = noise.astype(np.float64)
    noise_rms = float(np.sqrt(np.mean(y * y))) if n else 0.0
    for start, end in contacts_s:
        i0, i1 = (min(n, max(0, round(t * sr))) for t in (start, end))
        if i1 <= i0:
            continue
        sound = contact_sound(label, i1 - i0, sr, rng).astype(np.float64)
        if snr_db is not None:
            sound *= noise_rms * 10.0 ** (snr_db / 20.0) / CONTACT_RMS[label]
        y[i0:i1] += sound
    return np.asarray(y, dtype=np.float32)

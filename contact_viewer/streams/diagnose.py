"""Which reading (sample coding x rate x channels) a sample of raw audio bytes is.

One job: rank the candidate readings of a byte sample. A reading is judged twice:

* **Duration fit**: the bytes a second it reads (``width x channels x rate``) against the
  bytes a second the messages carried (their byte count over their time span). Its
  ``duration_ratio`` is decoded duration over the messages' span (1: a perfect fit); a
  reading more than :data:`FIT_TOLERANCE` off is no candidate.
* **Plausibility** of the samples it decodes (:func:`plausibility`): what coding them costs,
  in bits a byte, under FLAC's fixed predictors: audio is predictable from one sample to the
  next and its low bits are quiet, bit patterns are not (the low halves of float32 bytes read
  as int16, byte-swapped integers, misaligned frames), and interleaved channels read as one
  alternate between them (so the right channel count is the cheapest); plus a penalty for
  samples that cannot be audio: not finite or outside full scale (int16 bytes read as float32
  give NaN, huge values and denormals), pinned at full scale (``S8`` read as ``U8`` flips
  between -1 and +1), or channels of full-scale white noise.

Readings that differ only in rate decode the same samples: the duration fit alone separates
them. Pure numpy; the caller samples the bytes (a few seconds are plenty) and measures the
messages' byte rate.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from contact_viewer.streams.audio import SAMPLE_FORMATS, SAMPLE_WIDTH, AudioFormat, decode_pcm

__all__ = [
    "CANDIDATE_CHANNELS",
    "CANDIDATE_RATES",
    "FIT_TOLERANCE",
    "Plausibility",
    "RankedReading",
    "Reading",
    "clear_winner",
    "plausibility",
    "rank_readings",
]

#: Rates (Hz) a reading is tried at: what sound cards record.
CANDIDATE_RATES: tuple[int, ...] = (8000, 11025, 16000, 22050, 24000, 32000, 44100, 48000,
                                    88200, 96000, 176400, 192000)
#: Channel counts a reading is tried with.
CANDIDATE_CHANNELS: tuple[int, ...] = (1, 2, 4, 8)
#: A reading whose decoded duration is more than this factor from the messages' span (either
#: way) is no candidate.
FIT_TOLERANCE = 1.2
#: Score (bits a byte) lost per unit of ``|ln(duration_ratio)|``: an 8.8 % misfit (44.1 kHz
#: read as 48 kHz) costs 0.17.
FIT_WEIGHT = 2.0
#: A winner is clear when its score beats the runner-up's by this much, in bits a sample of
#: the winner (a byte's margin times its width): reading mono as two channels at half the
#: rate costs noise-like sound 0.1-0.4 bits a sample.
CLEAR_MARGIN = 0.04
#: Bits a byte charged for a sample that cannot be audio (NaN, out of scale, a float bit
#: pattern, at full scale), on top of what it costs to code: more than any byte can cost.
IMPLAUSIBLE_BITS = 16.0
#: ``|x|`` from which a sample counts as at full scale.
NEAR_FULL_SCALE = 0.9
#: Float samples beyond this are outside any full scale (float audio may overshoot 1 a little).
FLOAT_LIMIT = 2.0
#: Nonzero float samples below this (2^-24, under a 24-bit step) are bit patterns, not audio.
FLOAT_TINY = 2.0**-24
#: A channel this loud (RMS, full scale) that no predictor helps is bit patterns, not sound.
NOISE_RMS = 0.25
#: Frames a block: the predictor order is chosen per block, as FLAC does.
BLOCK = 1024
#: Steps of the grid the samples are coded on, per full scale, by coding: the integer codings'
#: own steps; float codings on a 24-bit grid.
_GRID: dict[str, float] = {"S8": 2.0**7, "U8": 2.0**7, "S16LE": 2.0**15, "S16BE": 2.0**15,
                           "S24LE": 2.0**23, "S32LE": 2.0**31, "S32BE": 2.0**31}
_FLOAT_GRID = 2.0**23


@dataclass(frozen=True)
class Reading:
    """One way to read the bytes.

    Attributes:
        sample_format: one of ``SAMPLE_FORMATS`` (e.g. ``F32LE``).
        sample_rate: Hz.
        channels: interleaved channel count.
    """

    sample_format: str
    sample_rate: int
    channels: int

    @property
    def bytes_per_s(self) -> int:
        """Bytes this reading consumes per second of audio."""
        return SAMPLE_WIDTH[self.sample_format] * self.channels * self.sample_rate

    def options(self) -> str:
        """The command-line options that select it."""
        return (f"--audio-format {self.sample_format} --audio-rate {self.sample_rate} "
                f"--audio-channels {self.channels}")

    def __str__(self) -> str:
        return f"{self.sample_format}, {self.sample_rate} Hz, {self.channels} ch"


@dataclass(frozen=True)
class Plausibility:
    """How much decoded samples look like audio.

    Attributes:
        bits_per_byte: what coding the samples costs, in bits a byte of the payload: each
            channel's samples on the coding's integer grid, predicted by the best of FLAC's
            fixed predictors (orders 0-2) block by block, cost ``log2(1 + |residual|)``
            each. Audio is predictable and its low bits are quiet; bit patterns read the
            wrong way (the low halves of float32 bytes read as int16, byte-swapped or
            misaligned integers, interleaved channels read as one) are not.
        valid: fraction of samples that are finite, inside full scale and not float bit
            patterns (nonzero but below 2^-24), in [0, 1].
        at_full_scale: fraction of the valid samples at ``|x| >= NEAR_FULL_SCALE`` (``S8``
            read as ``U8`` flips between -1 and +1).
        noise_channels: fraction of channels that are loud white noise (RMS above
            :data:`NOISE_RMS`, no predictor helps).
    """

    bits_per_byte: float
    valid: float
    at_full_scale: float
    noise_channels: float

    @property
    def cost(self) -> float:
        """``bits_per_byte`` plus :data:`IMPLAUSIBLE_BITS` for every implausible part."""
        flawed = (1.0 - self.valid) + self.at_full_scale + self.noise_channels
        return self.bits_per_byte + IMPLAUSIBLE_BITS * flawed

    def problem(self) -> str:
        """The most telling flaw, for messages (empty when the samples look like audio)."""
        if self.valid < 0.99:
            return f"{100 * (1 - self.valid):.0f} % of samples NaN, out of scale or bit patterns"
        if self.noise_channels > 0:
            return "channels of full-scale bit-pattern noise"
        if self.at_full_scale > 0.01:
            return f"{100 * self.at_full_scale:.0f} % of samples at full scale"
        return ""


@dataclass(frozen=True)
class RankedReading:
    """A candidate reading and how it was judged.

    Attributes:
        reading: the reading.
        duration_ratio: decoded duration over the messages' span (None: no span known).
        plausibility: of the samples it decodes.
        score: ``-(plausibility.cost + FIT_WEIGHT * |ln(duration_ratio)|)``, bits a byte;
            higher is better.
    """

    reading: Reading
    duration_ratio: float | None
    plausibility: Plausibility
    score: float


def plausibility(samples: npt.NDArray[np.floating], *, sample_format: str) -> Plausibility:
    """Judge decoded samples of shape (n, channels), full scale [-1, 1], of ``sample_format``."""
    width = SAMPLE_WIDTH[sample_format]
    grid = _GRID.get(sample_format, _FLOAT_GRID)
    with np.errstate(all="ignore"):
        x = np.asarray(samples, dtype=np.float32)
        if x.size == 0:
            return Plausibility(bits_per_byte=8.0, valid=0.0, at_full_scale=0.0,
                                noise_channels=0.0)
        magnitude = np.abs(x)
        bad = ~np.isfinite(x)
        if sample_format not in _GRID:
            bad |= (magnitude > FLOAT_LIMIT) | ((magnitude > 0) & (magnitude < FLOAT_TINY))
    x = np.where(bad, np.float32(0), x) * np.float32(grid)
    good = ~bad
    n_good = int(good.sum())
    at_full = float(((magnitude >= NEAR_FULL_SCALE) & good).sum() / n_good) if n_good else 0.0
    n_frames, n_channels = x.shape
    n_blocks = max(1, n_frames // BLOCK)
    size = n_frames // n_blocks
    # (channels, blocks, frames): every reduction runs along contiguous memory.
    blocks = np.ascontiguousarray(x[: n_blocks * size].T).reshape(n_channels, n_blocks, size)
    # Residuals of FLAC's fixed predictors of orders 0, 1, 2 (the first samples dropped).
    first = blocks[..., 2:] - blocks[..., 1:-1]
    residuals = (blocks[..., 2:], first, first - (blocks[..., 1:-1] - blocks[..., :-2]))
    costs = np.stack([np.log2(np.float32(1) + np.abs(r)).mean(axis=-1) for r in residuals])
    best = costs.min(axis=0)  # (channels, blocks): the best order per channel and block
    bits_per_byte = float(best.mean()) / width
    rms = np.sqrt(np.mean(np.square(blocks / np.float32(grid)), axis=(1, 2)))
    white = costs[0].mean(axis=1) <= best.mean(axis=1) + 0.05  # no predictor helps
    noise = float(np.mean((rms > NOISE_RMS) & white))
    return Plausibility(bits_per_byte=bits_per_byte, valid=n_good / x.size,
                        at_full_scale=at_full, noise_channels=noise)


def rank_readings(
    sample: bytes | npt.NDArray[np.uint8],
    *,
    bytes_per_s: float | None,
    formats: Iterable[str] = tuple(SAMPLE_FORMATS),
    rates: Iterable[int] = CANDIDATE_RATES,
    channels: Iterable[int] = CANDIDATE_CHANNELS,
) -> list[RankedReading]:
    """Rank the readings of ``sample`` (the first bytes of the audio), best first.

    Args:
        sample: raw payload bytes from the start of the stream (a frame boundary).
        bytes_per_s: bytes a second the messages carried (None or <= 0: unknown; then only
            plausibility ranks, and readings differing only in rate tie).
        formats, rates, channels: the candidates (restrict them to what the user gave).

    Returns:
        Every candidate whose duration fits within :data:`FIT_TOLERANCE`, best score first
        (ties: the order of ``formats``, ``channels``, ``rates``).
    """
    raw = np.frombuffer(bytes(sample) if not isinstance(sample, np.ndarray) else sample,
                        dtype=np.uint8)
    rates = tuple(rates)
    known = bytes_per_s is not None and bytes_per_s > 0
    ranked: list[RankedReading] = []
    for fmt in formats:
        for n_channels in channels:
            fits: list[tuple[int, float | None]] = []
            for rate in rates:
                ratio = (bytes_per_s / Reading(fmt, rate, n_channels).bytes_per_s
                         if known and bytes_per_s is not None else None)
                if ratio is None or 1 / FIT_TOLERANCE <= ratio <= FIT_TOLERANCE:
                    fits.append((rate, ratio))
            if not fits:
                continue
            with np.errstate(all="ignore"):
                decoded = decode_pcm(raw, AudioFormat(fits[0][0], n_channels, fmt))
            judged = plausibility(decoded, sample_format=fmt)
            for rate, ratio in fits:
                misfit = abs(math.log(ratio)) if ratio is not None else 0.0
                ranked.append(RankedReading(Reading(fmt, rate, n_channels), ratio, judged,
                                            -judged.cost - FIT_WEIGHT * misfit))
    ranked.sort(key=lambda r: -r.score)  # stable: ties keep the candidates' order
    return ranked


def clear_winner(ranked: Sequence[RankedReading], *, margin: float = CLEAR_MARGIN
                 ) -> RankedReading | None:
    """The best reading when it looks like audio and beats the runner-up by ``margin`` bits
    a sample."""
    if not ranked or ranked[0].plausibility.problem():
        return None
    best = ranked[0]
    width = SAMPLE_WIDTH[best.reading.sample_format]
    if len(ranked) > 1 and (best.score - ranked[1].score) * width < margin:
        return None
    return best

"""Is the reading of a bag's audio right? Checked on its first seconds, before the work.

The reader hands its :class:`~contact_viewer.streams.audio.AudioAssembler` a
:class:`ReadingCheck`; the assembler calls it once, when the audio messages span
``CHECK_SPAN_S`` (or at the end of a shorter stream) and before any sample is decoded. It:

* measures the bytes a second the messages carry (a least-squares line through their times
  and byte counts, so bursts of messages do not matter);
* refuses a reading whose audio would last more than ``FIT_TOLERANCE`` times longer or
  shorter than its messages span (StreamError naming the readings that fit), unless the user
  forces it (``ReadOptions.force_reading``): audio at 3 Hz would otherwise be decoded into
  days of samples before anything notices;
* without ``AudioInfo``, ranks the readings of the first bytes
  (:mod:`~contact_viewer.streams.diagnose`): ``--audio-format auto`` takes the clear winner
  and says so; otherwise the winner is named as options to paste when it differs from the
  reading in use, and only the options the user did not give are asked for.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contact_viewer.errors import StreamError
from contact_viewer.streams.audio import SAMPLE_FORMATS, AudioAssembler, AudioFormat
from contact_viewer.streams.diagnose import (
    FIT_TOLERANCE,
    RankedReading,
    Reading,
    clear_winner,
    rank_readings,
)
from contact_viewer.units import NS_PER_S

#: ``--audio-format auto``.
AUTO = "auto"
#: Messages spanning less than this (seconds) are too short to call a reading wrong.
MIN_SPAN_S = 1.0


def message_bytes_per_s(early: Sequence[tuple[int, int]]) -> float | None:
    """Bytes a second the messages carried: the slope of a least-squares line through
    (payload bytes before each message, its time ns). None with fewer than two distinct times.
    """
    if len(early) < 2:
        return None
    t = np.asarray([e[0] for e in early], np.float64) / NS_PER_S
    b = np.asarray([e[1] for e in early], np.float64)
    t -= t.mean()
    if not np.any(t):
        return None
    slope = float(np.dot(t, b - b.mean()) / np.dot(t, t))
    return slope if slope > 0 else None


def _reading(fmt: AudioFormat) -> Reading:
    return Reading(fmt.sample_format, fmt.sample_rate, fmt.channels)


def _fits(ranked: Sequence[RankedReading], *, as_options: bool = True) -> str:
    """The readings that fit, for messages: the clear winner, else the best few; as options
    to paste (or as readings, where options cannot change it)."""
    def name(r: RankedReading) -> str:
        return r.reading.options() if as_options else str(r.reading)

    winner = clear_winner(ranked)
    if winner is not None:
        return f"the bytes fit {name(winner)}"
    plausible = [r for r in ranked if not r.plausibility.problem()][:3] or list(ranked[:3])
    if not plausible:
        return "no reading of 1-8 channels at a common rate fits"
    return "readings that fit: " + "; ".join(name(r) for r in plausible)


@dataclass(frozen=True)
class ReadingCheck:
    """The check of one bag's audio reading (``AudioAssembler.check``).

    Attributes:
        path: the bag (named in errors).
        given_format: ``--audio-format`` as given (canonical name or ``auto``), or None.
        given_rate: ``--audio-rate`` (Hz), or None.
        given_channels: ``--audio-channels``, or None.
        force: ``--force-reading``: a reading whose duration is far from the messages' span
            is read anyway (the stream's duration warning still says so).
        coding: the coding the message type fixes (typed sample arrays), None for bytes:
            then only rate and channels are diagnosed.
    """

    path: Path
    given_format: str | None = None
    given_rate: int | None = None
    given_channels: int | None = None
    force: bool = False
    coding: str | None = None

    def _rank(self, audio: AudioAssembler, bytes_per_s: float | None) -> list[RankedReading]:
        formats = (self.coding,) if self.coding else tuple(SAMPLE_FORMATS)
        return rank_readings(audio.sample, bytes_per_s=bytes_per_s, formats=formats)

    def __call__(self, audio: AudioAssembler) -> None:
        from_info = audio.info_format is not None
        bytes_per_s = message_bytes_per_s(audio.early)
        span_s = (audio.early[-1][0] - audio.early[0][0]) / NS_PER_S if audio.early else 0.0
        ranked = [] if from_info else self._rank(audio, bytes_per_s)
        if self.given_format == AUTO and not from_info:
            self._choose(audio, ranked)
        fmt = audio.format
        ratio = bytes_per_s / _reading(fmt).bytes_per_s if bytes_per_s else None
        if ratio is not None and span_s >= MIN_SPAN_S and not self.force and not (
                1 / FIT_TOLERANCE <= ratio <= FIT_TOLERANCE):
            how = "as its AudioInfo says" if from_info else "as"
            ranked = ranked or self._rank(audio, bytes_per_s)
            fits = (f"{_fits(ranked, as_options=False)}: the AudioInfo is wrong" if from_info
                    else _fits(ranked) + (" (or pass --audio-format auto)"
                                          if clear_winner(ranked) is not None else ""))
            raise StreamError(
                f"{audio.topic}: read {how} {_reading(fmt)}, its audio would last "
                f"{ratio * span_s:.2f} s where its first messages span {span_s:.2f} s "
                f"({ratio:.3g} times as long); {fits}; --force-reading reads it anyway",
                path=self.path)
        if not from_info:
            self._hint(audio, fmt, ranked)

    def _choose(self, audio: AudioAssembler, ranked: list[RankedReading]) -> None:
        """``--audio-format auto``: the clear winner among the readings the options allow."""
        allowed = [r for r in ranked
                   if self.given_rate in (None, r.reading.sample_rate)
                   and self.given_channels in (None, r.reading.channels)]
        winner = clear_winner(allowed)
        if winner is None:
            raise StreamError(
                f"{audio.topic}: --audio-format auto cannot tell how its audio is coded "
                f"(no AudioInfo; {_fits(allowed)}); give the reading with --audio-format, "
                "--audio-rate and --audio-channels", path=self.path)
        r = winner.reading
        audio.set_format(AudioFormat(r.sample_rate, r.channels, r.sample_format, source="auto"))
        best = clear_winner(ranked)
        better = (f"; {best.reading.options()} fits its bytes better" if best is not None
                  and best.reading != r else "")
        audio.notes.append(f"{audio.topic}: no AudioInfo; --audio-format auto read it as "
                           f"{r.options()}{better}")

    def _hint(self, audio: AudioAssembler, fmt: AudioFormat,
              ranked: list[RankedReading]) -> None:
        """Without AudioInfo: name the best reading where it is not the one in use, and ask
        only for the options not given."""
        winner = clear_winner(ranked)
        other = winner is not None and winner.reading != _reading(fmt)
        audio.hint = _fits(ranked) if other or winner is None else ""
        if fmt.source == "auto":
            return
        missing = [flag for flag, value in (("--audio-format", self.given_format or self.coding),
                                            ("--audio-rate", self.given_rate),
                                            ("--audio-channels", self.given_channels))
                   if value is None]
        if other and winner is not None:
            audio.notes.append(
                f"{audio.topic}: no AudioInfo, and its bytes do not look like "
                f"{_reading(fmt)}: they look like {winner.reading.options()} (or pass "
                "--audio-format auto)")
        elif missing and not self.coding:  # typed samples: the reader's own note says it
            audio.notes.append(f"{audio.topic}: no AudioInfo; assuming {_reading(fmt)} "
                               f"(set {'/'.join(missing)})")


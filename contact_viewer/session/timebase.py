"""One bag's three time bases and the only conversions between them.

A bag's streams are timed in three ways:

- **bag time**: int64 nanoseconds on the bag's clock (``BagData.start_ns``, frame and force
  times, Rerun's ``bag_time`` timeline);
- **seconds from the bag's start** (float): seconds after the bag's first message, the
  time base of label files, ``Analysis.segments``, exports and ``goto T``;
- **the audio's own base**: sample index ``i`` (sample ``i`` is at
  ``audio_start_ns + i / sample_rate``), or seconds from the first audio sample (the
  segmentation's and the windows' times, :class:`~contact_viewer.segments.windows.Window`).

The first audio sample can lie before the bag's first message (a receive time marks the end
of its buffer, see ``streams.audio``), so :attr:`Timebase.audio_offset_s` can be negative.

:class:`Timebase` is the one place these convert; every other module asks it (scalars give
scalars, arrays / sequences give numpy arrays). Seconds to nanoseconds round to the nearest
nanosecond; seconds to samples round to the nearest sample; samples to nanoseconds floor
(``i * 10**9 // sample_rate``, exact in int64, as the reader times its samples).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, overload

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import StreamError
from contact_viewer.units import NS_PER_S

if TYPE_CHECKING:
    from contact_viewer.segments.segment import Segment
    from contact_viewer.streams.types import BagData

#: Several times at once: a numpy array or a sequence of numbers.
Times = npt.NDArray[Any] | Sequence[float] | Sequence[int]


def _ns(t_s: float | Times) -> npt.NDArray[np.int64]:
    """Seconds to whole nanoseconds, nearest (half to even, as ``round``)."""
    return np.rint(np.asarray(t_s, np.float64) * NS_PER_S).astype(np.int64)


def _out(x: npt.NDArray[np.float64]) -> float | npt.NDArray[np.float64]:
    """A 0-d result as a Python float, else the array."""
    return float(x) if x.ndim == 0 else x


def _out_int(x: npt.NDArray[np.int64]) -> int | npt.NDArray[np.int64]:
    """A 0-d result as a Python int, else the array."""
    return int(x) if x.ndim == 0 else x


@dataclass(frozen=True)
class Timebase:
    """Bag nanoseconds <-> seconds from the bag's start <-> audio sample index.

    Attributes:
        start_ns: bag time of the bag's first message (any topic), ns.
        audio_start_ns: bag time of the first audio sample, ns (``start_ns`` without audio).
        sample_rate: the audio's rate, Hz; 0 when the bag has no audio (then the sample
            conversions raise StreamError).
    """

    start_ns: int
    audio_start_ns: int
    sample_rate: int = 0

    def __post_init__(self) -> None:
        if self.sample_rate < 0:
            raise StreamError(f"sample rate {self.sample_rate!r} Hz must be >= 0")

    @classmethod
    def of(cls, data: BagData) -> Timebase:
        """The timebase of a bag as read (its first message, its audio's first sample)."""
        audio = data.audio
        if audio is None:
            return cls(int(data.start_ns), int(data.start_ns), 0)
        return cls(int(data.start_ns), int(audio.t0_ns), int(audio.sample_rate))

    @property
    def has_audio(self) -> bool:
        return self.sample_rate > 0

    @property
    def audio_offset_s(self) -> float:
        """Seconds from the bag's first message to the first audio sample (may be < 0;
        0 without audio)."""
        return (self.audio_start_ns - self.start_ns) / NS_PER_S

    def _rate(self) -> int:
        if self.sample_rate <= 0:
            raise StreamError("the bag has no audio: there is no sample index to convert")
        return self.sample_rate

    # -- bag ns <-> seconds from the bag's start ---------------------------------------------

    @overload
    def to_s(self, t_ns: int) -> float: ...
    @overload
    def to_s(self, t_ns: Times) -> npt.NDArray[np.float64]: ...
    def to_s(self, t_ns: int | Times) -> float | npt.NDArray[np.float64]:
        """Bag time (ns) to seconds from the bag's first message."""
        return _out((np.asarray(t_ns, np.int64) - self.start_ns) / NS_PER_S)

    @overload
    def to_ns(self, t_s: float) -> int: ...
    @overload
    def to_ns(self, t_s: Times) -> npt.NDArray[np.int64]: ...
    def to_ns(self, t_s: float | Times) -> int | npt.NDArray[np.int64]:
        """Seconds from the bag's first message to bag time (ns, nearest)."""
        return _out_int(self.start_ns + _ns(t_s))

    # -- audio samples <-> seconds from the bag's start ---------------------------------------

    @overload
    def sample_to_s(self, i: int) -> float: ...
    @overload
    def sample_to_s(self, i: Times) -> npt.NDArray[np.float64]: ...
    def sample_to_s(self, i: int | Times) -> float | npt.NDArray[np.float64]:
        """Audio sample index to seconds from the bag's first message."""
        return _out(self.audio_offset_s + np.asarray(i, np.int64) / self._rate())

    @overload
    def s_to_sample(self, t_s: float) -> int: ...
    @overload
    def s_to_sample(self, t_s: Times) -> npt.NDArray[np.int64]: ...
    def s_to_sample(self, t_s: float | Times) -> int | npt.NDArray[np.int64]:
        """Seconds from the bag's first message to the nearest audio sample index (may be
        negative or past the last sample: not clipped)."""
        rate = self._rate()
        t = np.asarray(t_s, np.float64)
        return _out_int(np.rint((t - self.audio_offset_s) * rate).astype(np.int64))

    @overload
    def sample_to_ns(self, i: int) -> int: ...
    @overload
    def sample_to_ns(self, i: Times) -> npt.NDArray[np.int64]: ...
    def sample_to_ns(self, i: int | Times) -> int | npt.NDArray[np.int64]:
        """Audio sample index to bag time (ns), ``audio_start_ns + i * 10**9 // rate``."""
        rate = self._rate()
        return _out_int(self.audio_start_ns + np.asarray(i, np.int64) * NS_PER_S // rate)

    # -- seconds from the first audio sample (segmentation, windows) --------------------------

    @overload
    def audio_s_to_s(self, t: float) -> float: ...
    @overload
    def audio_s_to_s(self, t: Times) -> npt.NDArray[np.float64]: ...
    def audio_s_to_s(self, t: float | Times) -> float | npt.NDArray[np.float64]:
        """Seconds from the first audio sample to seconds from the bag's first message."""
        return _out(np.asarray(t, np.float64) + self.audio_offset_s)

    @overload
    def s_to_audio_s(self, t_s: float) -> float: ...
    @overload
    def s_to_audio_s(self, t_s: Times) -> npt.NDArray[np.float64]: ...
    def s_to_audio_s(self, t_s: float | Times) -> float | npt.NDArray[np.float64]:
        """Seconds from the bag's first message to seconds from the first audio sample."""
        return _out(np.asarray(t_s, np.float64) - self.audio_offset_s)

    @overload
    def audio_s_to_ns(self, t: float) -> int: ...
    @overload
    def audio_s_to_ns(self, t: Times) -> npt.NDArray[np.int64]: ...
    def audio_s_to_ns(self, t: float | Times) -> int | npt.NDArray[np.int64]:
        """Seconds from the first audio sample to bag time (ns, nearest)."""
        return _out_int(self.audio_start_ns + _ns(t))

    @overload
    def ns_to_audio_s(self, t_ns: int) -> float: ...
    @overload
    def ns_to_audio_s(self, t_ns: Times) -> npt.NDArray[np.float64]: ...
    def ns_to_audio_s(self, t_ns: int | Times) -> float | npt.NDArray[np.float64]:
        """Bag time (ns) to seconds from the first audio sample."""
        return _out((np.asarray(t_ns, np.int64) - self.audio_start_ns) / NS_PER_S)

    # -- intervals ---------------------------------------------------------------------------

    def segments_to_s(self, segments: Sequence[Segment]) -> tuple[Segment, ...]:
        """Intervals timed from the first audio sample (``segment_audio``'s) to seconds from
        the bag's first message (label files', ``Analysis.segments``)."""
        offset = self.audio_offset_s
        return tuple(s.shifted(offset) for s in segments)

    def segments_to_audio_s(self, segments: Sequence[Segment]) -> tuple[Segment, ...]:
        """Intervals in seconds from the bag's first message to seconds from the first audio
        sample (``plan_windows``' time base)."""
        offset = self.audio_offset_s
        return tuple(s.shifted(-offset) for s in segments)

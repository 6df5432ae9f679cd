"""Bags for the command-function tests, written as real recorders write them (no AudioInfo,
receive times at the end of large buffers, the reader told the audio format), and what their
saved recordings hold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.streams.options import ReadOptions
from contact_viewer.synthetic import BagSpec, BagTruth
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.waveform import bin_samples

#: Planted contacts, seconds from the bag's first message.
CONTACTS = ((2.0, 4.0), (5.5, 7.0))
#: How far a found contact edge may lie from the planted one, seconds.
TOLERANCE_S = 0.05
#: The robot recorder: 44.1 kHz stereo float, 8192-sample buffers, no AudioInfo.
ROBOT_READ = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")


def probe_spec(label: str = "leaf", seed: int = 1) -> BagSpec:
    """A hand-held probe bag: 22050 Hz mono S16LE in 4096-sample buffers, no AudioInfo."""
    return BagSpec(label=label, seed=seed, duration_s=8.0, contacts=CONTACTS,
                   samples_per_message=4096, audio_info=False, width=64, height=48, fps=10.0)


def robot_spec(label: str = "trunk", seed: int = 3) -> BagSpec:
    """A robot bag: the robot's steady hum, 44.1 kHz stereo F32LE in 8192-sample buffers
    received in bursts, no AudioInfo."""
    return BagSpec(label=label, seed=seed, duration_s=8.0, contacts=CONTACTS,
                   embodiment="robot", sample_rate=44100, channels=2, audio_format="F32LE",
                   samples_per_message=8192, audio_info=False, bursty=True, width=64,
                   height=48, fps=10.0)


def assert_planted(found: list[tuple[float, float]],
                   planted: tuple[tuple[float, float], ...] = CONTACTS) -> None:
    """Found contacts are the planted ones, edge by edge within TOLERANCE_S."""
    assert len(found) == len(planted), (found, planted)
    for (s, e), (ps, pe) in zip(found, planted, strict=True):
        assert abs(s - ps) <= TOLERANCE_S and abs(e - pe) <= TOLERANCE_S, (found, planted)


def _store(rrd: Path) -> object:
    reader = RrdReader(rrd)
    assert len(list(reader.recordings())) == 1
    return reader.stream().collect()


def waveform_points(rrd: Path, entity: str = paths.AUDIO_WAVEFORM
                    ) -> npt.NDArray[np.int64]:
    """Bag times (ns) of the points logged on a waveform entity of a saved recording."""
    table = _store(rrd).reader(index=paths.TIMELINE,  # type: ignore[attr-defined]
                               contents=entity).to_arrow_table()
    table = table.filter(pc.is_valid(table[f"{entity}:Scalars:scalars"]))
    return np.asarray(table[paths.TIMELINE].cast(pa.int64()).to_numpy(), np.int64)


def waveform_bins(rrd: Path, truth: BagTruth, entity: str = paths.AUDIO_WAVEFORM) -> int:
    """How many of the audio's waveform bins (``viewer.waveform``: per 1 ms its lowest and
    highest sample) hold a point of ``entity``; :func:`audio_bins` when none is missing."""
    t = waveform_points(rrd, entity)
    index = np.round((t - truth.audio_t0_ns) * truth.sample_rate / NS_PER_S).astype(np.int64)
    return int(np.unique(index // bin_samples(truth.sample_rate)).size)


def audio_bins(truth: BagTruth) -> int:
    """Waveform bins of the planted audio (the last one partial)."""
    return -(-truth.n_audio_samples // bin_samples(truth.sample_rate))


def contact_lane(rrd: Path, start_ns: int) -> list[tuple[float, float]]:
    """The contact intervals of the interval lane, seconds from the bag's first message."""
    table = _store(rrd).reader(index=paths.TIMELINE,  # type: ignore[attr-defined]
                               contents=paths.SEGMENTS_AUTO).to_arrow_table()
    column = f"{paths.SEGMENTS_AUTO}:StateChange:state"
    assert column in table.column_names, table.column_names
    table = table.filter(pc.is_valid(table[column])).sort_by(paths.TIMELINE)
    rows = [(t, v) for t, v in zip(np.asarray(table[paths.TIMELINE].cast("int64").to_numpy(),
                                              np.int64).tolist(),
                                   table[column].to_pylist(), strict=True) if v]  # no clears
    times = [t for t, _ in rows]
    states = [v[0] if isinstance(v, list) else v for _, v in rows]
    out: list[tuple[float, float]] = []
    for i, (t, state) in enumerate(zip(times, states, strict=True)):
        if state and state != AMBIENT:
            end = times[i + 1] if i + 1 < len(times) else t
            out.append(((t - start_ns) / NS_PER_S, (end - start_ns) / NS_PER_S))
    return out

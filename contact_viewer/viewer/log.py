"""Logging a bag's streams and analysis into a Rerun recording.

Bulk data goes through ``send_columns`` (one call per block, not one ``log`` per sample).
The camera frames are ``viewer.frames``', the waveform panels ``viewer.waveform``'s, the
spectrogram panels ``viewer.mel``'s.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Iterator, Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr

from blueprints import paths
from contact_viewer.segments.classes import MANUAL_SUFFIX, lane_states
from contact_viewer.segments.force import Disagreement
from contact_viewer.segments.segment import Segment, SegmentationResult
from contact_viewer.session.timebase import Timebase
from contact_viewer.streams.types import WrenchStream
from contact_viewer.viewer import strip
from contact_viewer.viewer.flushing import Flusher, release_freed
from contact_viewer.viewer.frames import blob_array

# (re-exported: ``log.timestamps`` / ``log.set_time`` are what the loggers use)
from contact_viewer.viewer.timelines import set_time as set_time
from contact_viewer.viewer.timelines import timestamps as timestamps

#: Seconds of audio in one WAV asset of the playable clip (:func:`log_audio_clip`): 13 MB
#: at 22.05 kHz.
CLIP_PART_S = 300.0

UNKNOWN_COLOR = (158, 158, 158)
#: Floor of the dB envelope view (E(t) and thresholds as ``20 log10``), dB.
DB_FLOOR = -120.0
#: Force and envelope samples per ``send_columns`` call (bounds the calls' temporaries on
#: long bags).
FORCE_BLOCK = 1 << 16

#: Series colours, each readable on the viewer's dark and light themes (relative luminance
#: 0.08-0.8; tests/viewer/test_colours.py reads them back from a recording).
SERIES_COLORS: dict[str, tuple[int, int, int]] = {
    "raw": (66, 133, 244),
    "denoised": (230, 150, 20),
    "E(t)": (142, 97, 255),
    "T_contact": (229, 57, 53),
    "T_non-contact": (0, 160, 180),
    "|F|": (245, 124, 0),
}


def log_styles(rec: rr.RecordingStream) -> None:
    """Static series styles (names, colours) and the class colours of the state lanes."""
    c = SERIES_COLORS
    # MinMax: each pixel column shows the extent of the samples under it (viewer.waveform).
    rec.log(paths.AUDIO_WAVEFORM, rr.SeriesLines(names="raw", colors=c["raw"], widths=1.0,
                                                 aggregation_policy="MinMax"), static=True)
    rec.log(paths.AUDIO_DENOISED, rr.SeriesLines(names="denoised", colors=c["denoised"],
                                                 widths=1.0, aggregation_policy="MinMax"),
            static=True)
    for env, t_c, t_nc, unit in ((paths.AUDIO_ENVELOPE, paths.AUDIO_T_CONTACT,
                                  paths.AUDIO_T_NON_CONTACT, ""),
                                 (paths.AUDIO_ENVELOPE_DB, paths.AUDIO_T_CONTACT_DB,
                                  paths.AUDIO_T_NON_CONTACT_DB, " (dB)")):
        rec.log(env, rr.SeriesLines(names=f"E(t){unit}", colors=c["E(t)"], widths=1.5),
                static=True)
        rec.log(t_c, rr.SeriesLines(names=f"T_contact{unit}", colors=c["T_contact"],
                                    widths=1.5), static=True)
        rec.log(t_nc, rr.SeriesLines(names=f"T_non-contact{unit}", colors=c["T_non-contact"],
                                     widths=1.5), static=True)
    rec.log(paths.FORCE_XYZ, rr.SeriesLines(names=list(paths.FORCE_NAMES),
                                            colors=[(230, 80, 80), (80, 200, 80), (80, 120, 240)]),
            static=True)
    rec.log(paths.TORQUE_XYZ, rr.SeriesLines(names=list(paths.TORQUE_NAMES),
                                             colors=[(240, 160, 160), (160, 230, 160),
                                                     (160, 180, 250)]), static=True)
    rec.log(paths.FORCE_MAGNITUDE, rr.SeriesLines(names="|F|", colors=c["|F|"], widths=2.0),
            static=True)
    for lane in (paths.SEGMENTS_AUTO, paths.SEGMENTS_FORCE, paths.MODEL_PREDICTION):
        log_state_configuration(rec, lane)


def log_state_configuration(rec: rr.RecordingStream, entity: str) -> None:
    values, labels, colors = lane_states()
    rec.log(entity, rr.StateConfiguration(values=values, labels=labels, colors=colors),
            static=True)


def log_envelope(rec: rr.RecordingStream, result: SegmentationResult, tb: Timebase) -> None:
    """E(t) and the two threshold lines (each a two-point line over the whole signal);
    ``result``'s times are seconds from the first audio sample."""
    times_s = result.envelope_times_s
    for start in range(0, result.envelope.size, FORCE_BLOCK):  # bounded temporaries
        part = slice(start, start + FORCE_BLOCK)
        index = timestamps(tb.audio_s_to_ns(times_s[part]), tb.start_ns)
        envelope = result.envelope[part].astype(np.float64)
        rec.send_columns(paths.AUDIO_ENVELOPE, indexes=index,
                         columns=rr.Scalars.columns(scalars=envelope))
        rec.send_columns(paths.AUDIO_ENVELOPE_DB, indexes=index,
                         columns=rr.Scalars.columns(scalars=to_db(envelope)))
    t0_ns = tb.audio_start_ns
    end_ns = int(tb.audio_s_to_ns(times_s[-1:])[0]) if result.envelope.size else t0_ns
    span = timestamps([t0_ns, end_ns], tb.start_ns)
    for entity, db_entity, value in (
            (paths.AUDIO_T_CONTACT, paths.AUDIO_T_CONTACT_DB, result.t_contact),
            (paths.AUDIO_T_NON_CONTACT, paths.AUDIO_T_NON_CONTACT_DB, result.t_non_contact)):
        rec.send_columns(entity, indexes=span, columns=rr.Scalars.columns(scalars=[value, value]))
        level = float(to_db(np.asarray([value]))[0])
        rec.send_columns(db_entity, indexes=span,
                         columns=rr.Scalars.columns(scalars=[level, level]))


def to_db(x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``20 log10 |x|`` in dB, never below :data:`DB_FLOOR` (0 and negatives give the floor)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 20.0 * np.log10(np.abs(np.asarray(x, np.float64)))
    return np.maximum(np.nan_to_num(db, nan=DB_FLOOR, neginf=DB_FLOOR), DB_FLOOR)


def state_changes(segments: Sequence[Segment], tb: Timebase) -> tuple[list[int], list[str]]:
    """State-lane changes: the label at each start (``leaf (manual)`` for a manual interval),
    "" (a reset) at ends not followed at once.

    ``segments`` are seconds from the bag's first message; the times are bag ns.
    """
    times: list[int] = []
    states: list[str] = []
    ordered = sorted(segments, key=lambda s: s.start_s)
    starts = tb.to_ns([s.start_s for s in ordered]).tolist()
    ends = tb.to_ns([s.end_s for s in ordered]).tolist()
    for i, seg in enumerate(ordered):
        t_start = starts[i]
        state = seg.label + (MANUAL_SUFFIX if seg.source == "manual" else "")
        if times and times[-1] == t_start:
            states[-1] = state  # the previous interval ends where this one starts
        else:
            times.append(t_start)
            states.append(state)
        t_end = ends[i]
        next_start = starts[i + 1] if i + 1 < len(ordered) else None
        if next_start != t_end:
            times.append(t_end)
            states.append("")
    return times, states


def log_segments(rec: rr.RecordingStream, segments: Sequence[Segment], tb: Timebase, *,
                 entity: str = paths.SEGMENTS_AUTO, events: bool = True) -> None:
    """Intervals as a state lane (class colours) and on the aligned strip
    (``viewer.strip``), plus one text-log entry per start and end."""
    rec.log(entity, rr.Clear(recursive=False))  # a re-log replaces the previous lane
    times, states = state_changes(segments, tb)
    if times:
        rec.send_columns(entity, indexes=timestamps(times, tb.start_ns),
                         columns=rr.StateChange.columns(state=states))
    on_strip = paths.strip_lane(entity)
    strip.log_lane(rec, on_strip, times, states, tb.start_ns,
                   level=strip.LANE_LEVELS.get(on_strip, strip.LANE_LEVELS[
                       paths.strip_lane(paths.SEGMENTS_AUTO)]), name="truth", clear=True)
    if events:
        log_interval_events(rec, segments, tb)


def log_interval_events(rec: rr.RecordingStream, segments: Sequence[Segment], tb: Timebase,
                        entity: str = paths.SEGMENT_EVENTS) -> None:
    """One text-log entry per interval start and end (INFO for contact, DEBUG for none)."""
    if not segments:
        return
    ev_times: list[int] = []
    texts: list[str] = []
    levels: list[str] = []
    for i, seg in enumerate(segments):
        kind = "contact" if seg.contact else "non-contact"
        for t, what in ((seg.start_s, "start"), (seg.end_s, "end")):
            ev_times.append(tb.to_ns(t))
            texts.append(f"interval {i} {what}: {kind} {seg.label} "
                         f"[{seg.start_s:.3f} s, {seg.end_s:.3f} s] ({seg.source})")
            levels.append("INFO" if seg.contact else "DEBUG")
    order = np.argsort(ev_times, kind="stable")
    rec.send_columns(entity,
                     indexes=timestamps(np.asarray(ev_times)[order], tb.start_ns),
                     columns=rr.TextLog.columns(text=[texts[i] for i in order],
                                                level=[levels[i] for i in order]))


def wav_header(n_frames: int, sample_rate: int) -> bytes:
    """The 44-byte header of a mono 16-bit PCM WAV of ``n_frames`` samples at
    ``sample_rate`` Hz (the one the ``wave`` module writes)."""
    data = 2 * n_frames
    return struct.pack("<4sI4s4sIHHIIHH4sI", b"RIFF", 36 + data, b"WAVE", b"fmt ", 16, 1, 1,
                       int(sample_rate), 2 * int(sample_rate), 2, 16, b"data", data)


def wav_from_blocks(blocks: Callable[[], Iterable[npt.NDArray[np.floating]]], n_samples: int,
                    sample_rate: int, lead: int = 0) -> npt.NDArray[np.uint8]:
    """16-bit PCM WAV file (its bytes as a uint8 array) of a mono float signal given as
    consecutive blocks (``blocks()`` is called twice: for the peak, then for the samples;
    ``n_samples`` in all), peak-normalised when it would clip, after ``lead`` samples of
    silence: :func:`wav_parts` in one part."""
    (_, wav), = wav_parts(blocks, n_samples, sample_rate, lead, part_samples=lead + n_samples)
    return wav


def wav_parts(blocks: Callable[[], Iterable[npt.NDArray[np.floating]]], n_samples: int,
              sample_rate: int, lead: int = 0, *, part_samples: int
              ) -> Iterator[tuple[int, npt.NDArray[np.uint8]]]:
    """The WAV of :func:`wav_from_blocks` cut into consecutive WAV files of ``part_samples``
    samples each (the last one shorter), each given as (its first sample's index counted
    from the start of the lead, its bytes) once complete: each part's array is allocated
    once and filled block by block, and the whole signal is never one copy. All parts share
    one scale (the whole signal's peak), so together they are the one WAV's samples."""
    peak = 0.0
    for block in blocks():
        if block.size:
            peak = max(peak, float(np.max(block)), -float(np.min(block)))
    scale = 1.0 / peak if peak > 1.0 else 1.0
    total = lead + n_samples
    part_samples = max(1, int(part_samples))

    def new_part(first: int) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.int16]]:
        size = min(part_samples, total - first)
        header = wav_header(size, sample_rate)
        wav = np.zeros(len(header) + 2 * size, np.uint8)  # a lead stays silent
        wav[:len(header)] = np.frombuffer(header, np.uint8)
        return wav, wav[len(header):].view("<i2")

    first = 0
    wav, pcm = new_part(0)
    at = lead  # where the next sample goes in the whole signal
    for block in blocks():
        scaled = np.clip(np.asarray(block, np.float64) * scale, -1.0, 1.0) * 32767
        done = 0
        while done < scaled.size:
            room = min(first + pcm.size - at, scaled.size - done)
            if room <= 0:  # this part is full: hand it over and start the next
                yield first, wav
                first += pcm.size
                wav, pcm = new_part(first)
                continue
            pcm[at - first:at - first + room] = scaled[done:done + room]  # truncated like astype
            at += room
            done += room
    while first + pcm.size < total:  # parts that are all lead (no samples reached them)
        yield first, wav
        first += pcm.size
        wav, pcm = new_part(first)
    yield first, wav


def log_audio_clip(rec: rr.RecordingStream,
                   blocks: Callable[[], Iterable[npt.NDArray[np.floating]]], n_samples: int,
                   tb: Timebase, *, part_s: float = CLIP_PART_S) -> None:
    """The audio (its mono mix as consecutive blocks: :func:`wav_parts`) as WAV assets of
    ``part_s`` seconds each on one entity, the first logged at the bag's start and
    silence-padded up to its first sample (when that comes after the bag's first message),
    each next one at its first sample's time. A take up to ``part_s`` long is one asset.

    Logged at the first audio sample instead, the audio view would have no data (and show an
    error) whenever the cursor sits before it, e.g. at the start of the timeline. The audio
    view shows (and plays) the asset logged last at or before the time cursor, from the
    cursor on: with parts, the one the cursor is in.

    Why parts: Rerun's encoding of one blob costs about three times its size again (one
    WAV of a 60-min take is 159 MB at 22.05 kHz: ~450 MB more while it is written); a
    5-min part is 13 MB. Each part is flushed before the next is made, and freed memory
    handed back first (:func:`release_freed`), so nothing else waits to be encoded beside
    it.
    """
    lead = max(0, -tb.s_to_sample(0.0))  # samples from the bag's start to the first one
    part_samples = max(1, round(part_s * tb.sample_rate))
    rec.flush()
    release_freed()
    for first, wav in wav_parts(blocks, n_samples, tb.sample_rate, lead,
                                part_samples=part_samples):
        t_ns = (min(tb.start_ns, tb.audio_start_ns) if first == 0
                else tb.sample_to_ns(first - lead))
        set_time(rec, t_ns, tb.start_ns)
        blob = blob_array([wav])
        del wav
        rec.log(paths.AUDIO_CLIP, rr.AssetAudio(contents=blob, media_type="audio/wav"))
        del blob
        rec.flush()


def log_force(rec: rr.RecordingStream, wrench: WrenchStream, tb: Timebase, *,
              series: bool = True) -> None:
    """Force x/y/z (N), torque x/y/z (N m) and |F| (N); |F| on its band of the aligned strip
    (``viewer.strip.FORCE_BAND``, the bag's largest |F| at its top). Sent
    :data:`FORCE_BLOCK` samples at a time. ``series`` False: the strip's |F| only (a live
    viewer whose layout shows no force panel)."""
    magnitude = np.asarray(wrench.force_magnitude, np.float64)
    top = float(magnitude.max()) if magnitude.size else 0.0
    rec.log(paths.STRIP_FORCE, rr.SeriesLines(names=f"|F| (top of its band: {top:.3g} N)",
                                              colors=SERIES_COLORS["|F|"], widths=1.5),
            static=True)
    flusher = Flusher(rec)
    for start in range(0, magnitude.size, FORCE_BLOCK):
        part = slice(start, start + FORCE_BLOCK)
        index = timestamps(wrench.t_ns[part], tb.start_ns)
        rec.send_columns(paths.STRIP_FORCE, indexes=index, columns=rr.Scalars.columns(
            scalars=strip.to_band(magnitude[part], strip.FORCE_BAND, top)))
        # 8 bytes a value and two 8-byte times a row of each entity sent
        flusher.sent(magnitude[part].size * 8 * ((1 + 3 + 3 + 1) + 4 * 2 if series else 1 + 2))
        if not series:
            continue
        rec.send_columns(paths.FORCE_XYZ, indexes=index,
                         columns=rr.Scalars.columns(scalars=wrench.values[part, :3]))
        rec.send_columns(paths.TORQUE_XYZ, indexes=index,
                         columns=rr.Scalars.columns(scalars=wrench.values[part, 3:]))
        rec.send_columns(paths.FORCE_MAGNITUDE, indexes=index,
                         columns=rr.Scalars.columns(scalars=magnitude[part]))


DISAGREEMENT_COLORS = {"audio_only": (229, 57, 53), "force_only": (142, 36, 170)}


def log_force_lanes(rec: rr.RecordingStream, force_intervals: Sequence[tuple[float, float]],
                    disagreement: Disagreement, tb: Timebase, label: str) -> None:
    """Force-detected contact, and where force and audio disagree, as two state lanes."""
    rec.log(paths.SEGMENTS_DISAGREEMENT, rr.StateConfiguration(
        values=list(DISAGREEMENT_COLORS), labels=["audio contact, no force", "force, no audio"],
        colors=list(DISAGREEMENT_COLORS.values())), static=True)
    lanes = (
        (paths.SEGMENTS_FORCE, [Segment(a, b, True, label) for a, b in force_intervals],
         "force check", None),
        (paths.SEGMENTS_DISAGREEMENT, [Segment(a, b, True, kind)
                                       for a, b, kind in disagreement.intervals],
         "force vs audio", DISAGREEMENT_COLORS),
    )
    for entity, segments, name, palette in lanes:
        times, states = state_changes(segments, tb)
        if times:
            rec.send_columns(entity, indexes=timestamps(times, tb.start_ns),
                             columns=rr.StateChange.columns(state=states))
        on_strip = paths.strip_lane(entity)
        strip.log_lane(rec, on_strip, times, states, tb.start_ns,
                       level=strip.LANE_LEVELS[on_strip], name=name, palette=palette)


def log_info(rec: rr.RecordingStream, markdown: str) -> None:
    rec.log(paths.INFO, rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)

"""The data of the page's aligned editing strip (``static/strip.js``), as JSON and a PNG.

The strip draws every row on one time axis (seconds from the bag's first message), so an
instant is one column in all of them. What it needs comes from the tune session as it is:
the current generation's envelope and thresholds (``session.tuning.Generation.result``),
the label document's intervals, the bag's force and its check (``BagSession.force``,
against the intervals as saved); times go through the session's
``session.timebase.Timebase`` only. The one thing the session does not hold, the whole-bag
mel spectrogram, is computed once on first request (``signals.spectrogram``) and kept.

Sizes: the envelope is sent at frame resolution (hop 128 at 22.05 kHz: 5.8 ms) up to
:data:`MAX_ENVELOPE_POINTS` frames, as min/max per bucket beyond; |F| as min/max per
bucket beyond :data:`MAX_FORCE_POINTS` samples; the mel as at most :data:`MEL_COLUMNS`
columns.
"""

from __future__ import annotations

import dataclasses
import io
import threading
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.force import force_magnitude
from contact_viewer.segments.segment import Segment, SegmentationResult
from contact_viewer.segments.windows import window_truths
from contact_viewer.session.tuning import TuningSession
from contact_viewer.signals.spectrogram import (
    downsample_frames,
    mel_spectrogram_blocks,
    to_uint8,
)

#: Envelope frames sent one by one up to this many; beyond, min and max per bucket.
MAX_ENVELOPE_POINTS = 20_000
#: Force samples sent one by one up to this many; beyond, min and max per bucket.
MAX_FORCE_POINTS = 8_000
#: Columns of the whole-bag mel image, at most.
MEL_COLUMNS = 4_096
#: The envelope's level floor, dB (full scale 1 = 0 dB): a silent frame is drawn here.
FLOOR_DB = -120.0
#: Colours of the mel image, low to high (magma's anchors; linear in between).
_MAGMA = np.array([(0, 0, 4), (28, 16, 68), (79, 18, 123), (129, 37, 129), (181, 54, 122),
                   (229, 80, 100), (251, 135, 97), (254, 194, 135), (252, 253, 191)], float)


def level_db(x: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """20 log10 of an envelope level (full scale 1 = 0 dB), floored at :data:`FLOOR_DB`."""
    a = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore"):
        db: npt.NDArray[np.float64] = np.maximum(20.0 * np.log10(np.maximum(a, 0.0)), FLOOR_DB)
    return db


def min_max(values: npt.NDArray[np.float64], buckets: int
            ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """Min and max of ``values`` over ``buckets`` equal runs of samples (the last shorter);
    returns (minima, maxima, samples a run)."""
    size = max(1, -(-values.size // max(1, buckets)))
    pad = (-values.size) % size
    padded = np.pad(values, (0, pad), mode="edge").reshape(-1, size)
    return padded.min(axis=1), padded.max(axis=1), size


def interval_json(seg: Segment) -> dict[str, Any]:
    """An interval as the page gets it: ``dataclasses.asdict(seg)`` (its fields, unrounded),
    without asdict's deep copies (hundreds of intervals a request on a long take)."""
    return {"start_s": seg.start_s, "end_s": seg.end_s, "contact": seg.contact,
            "label": seg.label, "source": seg.source}


def _rounded(x: npt.NDArray[np.float64], digits: int) -> list[float]:
    out: list[float] = np.round(x, digits).tolist()
    return out


def magma(levels: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """RGB of 0..255 levels on a magma-like colour scale, shape (*levels.shape, 3)."""
    pos = np.linspace(0.0, 255.0, len(_MAGMA))
    lut = np.stack([np.interp(np.arange(256), pos, _MAGMA[:, c]) for c in range(3)], axis=1)
    rgb: npt.NDArray[np.uint8] = lut.round().astype(np.uint8)[levels]
    return rgb


class StripData:
    """The strip's data for one tune session (the server holds one; thread-safe)."""

    def __init__(self, session: TuningSession) -> None:
        self.session = session
        self._lock = threading.Lock()
        self._mel: tuple[bytes, dict[str, Any]] | None = None
        #: The envelope's rows, for the envelope array they came from.
        self._envelope: tuple[npt.NDArray[np.floating], dict[str, Any]] | None = None
        self._force_series: dict[str, Any] | None = None
        #: (predictions, generation, their rows)
        self._model: tuple[object, int, dict[str, Any]] | None = None

    def payload(self) -> dict[str, Any]:
        """The strip's rows as JSON-ready values.

        ``frame`` is the envelope's frame grid (edges at ``edge0_s + k * hop_s``, where the
        automatic boundaries lie and where a dragged edge snaps); ``envelope`` has ``db``
        (one value a frame, centred at ``t0_s + k * dt_s``) or ``min_db``/``max_db`` (one
        bucket of ``dt_s`` seconds from ``t0_s + k * dt_s``); ``thresholds_db`` the two
        thresholds; ``intervals`` the document's; ``force`` |F| (bias-free, N), its
        threshold and the force check's lanes, or None; ``mel`` the image's extent, or None;
        ``model`` a model's lanes (``prediction`` and ``errors``: ``[start_s, end_s, state]``,
        as ``viewer.predictions.prediction_segments``, errors against the current
        intervals) when the session has predictions (``BagSession.predictions``), else None.
        """
        session = self.session
        tb = session.timebase
        result = session.result
        hop_s = float(result.params.hop_length) / float(result.sample_rate)
        t0_s = float(tb.audio_s_to_s(float(result.envelope_times_s[0]))) \
            if result.envelope_times_s.size else float(tb.audio_offset_s)
        envelope = self._envelope_rows(result, t0_s, hop_s)
        doc = session.doc
        return {
            "generation": session.generation.number,
            "start_ns": str(int(tb.to_ns(0.0))),
            "duration_s": float(session.duration_s),
            "label": doc.label,
            "frame": {"edge0_s": t0_s - hop_s / 2, "hop_s": hop_s},
            "envelope": envelope,
            "thresholds_db": {"contact": float(level_db(result.t_contact)),
                              "non_contact": float(level_db(result.t_non_contact))},
            "intervals": [{**interval_json(s), "manual": s.source == "manual"}
                          for s in doc.segments],
            "force": self._force(),
            "mel": self.mel()[1],
            "model": self._model_rows(),
        }

    def _model_rows(self) -> dict[str, Any] | None:
        """The model's ``prediction`` row (``viewer.predictions.prediction_segments``) and
        ``errors`` row: the windows whose prediction is not their truth under the *current*
        intervals (``segments.windows.window_truths``, the predictions' window rule), so an
        edit that fixes the truth clears them; kept per predictions and generation."""
        from contact_viewer.model.bagpass import BagPredictions
        from contact_viewer.viewer.predictions import prediction_segments

        result = self.session.bag.predictions
        if not isinstance(result, BagPredictions):
            return None
        generation = self.session.generation.number
        if self._model is None or self._model[0] is not result or self._model[1] != generation:
            spans = np.array([result.span_s(i) for i in range(len(result))],
                             dtype=np.float64).reshape(-1, 2)
            truth, _ = window_truths(spans[:, 0], spans[:, 1], self.session.doc.segments,
                                     rule=result.window_rule)
            current = dataclasses.replace(result, truth=truth)
            rows = {name: [[round(g.start_s, 6), round(g.end_s, 6), g.label]
                           for g in prediction_segments(current, errors=errors)]
                    for name, errors in (("prediction", False), ("errors", True))}
            self._model = (result, generation, rows)
        return self._model[2]

    def _envelope_rows(self, result: SegmentationResult, t0_s: float, hop_s: float
                       ) -> dict[str, Any]:
        """The envelope's rows, kept for the envelope they came from: an edit keeps it, and
        so does a threshold's change (its segmentation shares the envelope's array,
        ``segments.resegment``); a new smoothing makes new rows."""
        if self._envelope is not None and self._envelope[0] is result.envelope:
            return self._envelope[1]
        db = level_db(result.envelope)
        envelope: dict[str, Any]
        if db.size <= MAX_ENVELOPE_POINTS:
            envelope = {"t0_s": t0_s, "dt_s": hop_s, "db": _rounded(db, 2)}
        else:
            lo, hi, size = min_max(db, MAX_ENVELOPE_POINTS // 2)
            envelope = {"t0_s": t0_s - hop_s / 2, "dt_s": hop_s * size,
                        "min_db": _rounded(lo, 2), "max_db": _rounded(hi, 2)}
        self._envelope = (result.envelope, envelope)
        return envelope

    def _force(self) -> dict[str, Any] | None:
        bag = self.session.bag
        wrench = bag.data.wrench
        if wrench is None or wrench.t_ns.size == 0:
            return None
        if self._force_series is None:  # the bag's force does not change: made once
            t_s = np.asarray(self.session.timebase.to_s(wrench.t_ns), dtype=np.float64)
            magnitude = force_magnitude(wrench.values[:, :3])
            if t_s.size <= MAX_FORCE_POINTS:
                self._force_series = {"t_s": _rounded(t_s, 6), "n": _rounded(magnitude, 4)}
            else:
                lo, hi, size = min_max(magnitude, MAX_FORCE_POINTS // 2)
                self._force_series = {"t_s": _rounded(t_s[::size], 6), "min_n": _rounded(lo, 4),
                                      "max_n": _rounded(hi, 4)}
        out = dict(self._force_series)
        check = bag.force
        if check is not None:
            out.update(check.to_dict())
        return out

    def mel(self) -> tuple[bytes, dict[str, Any] | None]:
        """The whole-bag mel spectrogram as a PNG (low bands at the bottom) and its extent
        (``t0_s``/``t1_s``: the left edge of the first column and the right edge of the
        last, seconds from the bag's start); ``(b"", None)`` without audio."""
        with self._lock:
            if self._mel is None:
                self._mel = self._make_mel()
            return self._mel[0], (self._mel[1] or None)

    def _make_mel(self) -> tuple[bytes, dict[str, Any]]:
        from PIL import Image

        session = self.session
        analysis = session.bag.analysis
        if analysis.audio is None or analysis.audio.n_samples == 0:
            return b"", {}
        audio = analysis.audio
        # The analysis's when it holds one; else streamed from the audio and not kept (the
        # picture is): never the whole mono mix as float32.
        mel = analysis.mel if analysis.mel is not None else mel_spectrogram_blocks(
            (block for _, block in audio.mono_blocks()), session.sample_rate)
        averaged = downsample_frames(mel.db, MEL_COLUMNS)
        per_column = -(-mel.n_frames // averaged.shape[1])  # frames a column (last: fewer)
        image = magma(to_uint8(averaged))
        buffer = io.BytesIO()
        Image.fromarray(image, "RGB").save(buffer, format="PNG")
        tb = session.timebase
        # Frame k is centred at k hops: column j spans frames j*f .. (j+1)*f - 1.
        first = float(tb.audio_s_to_s(-mel.hop_s / 2))
        last_frames = mel.n_frames - per_column * (averaged.shape[1] - 1)
        last = float(tb.audio_s_to_s((mel.n_frames - 0.5) * mel.hop_s))
        # Columns are drawn equal: the last one's width is stretched to a whole column.
        width = (last - first) / (averaged.shape[1] - 1 + last_frames / per_column)
        return buffer.getvalue(), {"t0_s": first, "t1_s": first + width * averaged.shape[1],
                                   "columns": int(averaged.shape[1]),
                                   "rows": int(averaged.shape[0])}

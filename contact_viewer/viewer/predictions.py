"""A model's predictions in Rerun: per-bag lanes and series, and the evaluation summary.

Per bag (``contact-viewer BAG --model DIR``), logged after the normal view pass:

- ``paths.MODEL_PREDICTION``: the predicted class as a state lane beside the ground truth
  (``paths.SEGMENTS_AUTO``). Windows overlap, so each window owns the slot of one stride
  around its centre (``center ± min(stride, window) / 2``); equal neighbours merge.
- ``paths.model_probability(c)``: one series per class, a point per window at its centre.
- ``paths.MODEL_ERRORS``: a point at the centre of every window whose prediction differs
  from its truth (value: the wrong prediction's confidence, on the probabilities' 0-1 axis).
- ``paths.MODEL_ERROR_LANE``: the misclassified windows as a lane under the prediction lane,
  each slot's state ``truth -> prediction`` (equal neighbours merge).
- ``paths.MODEL_ERROR_EVENTS``: a text-log entry per such window, ``truth -> prediction
  (confidence 0.87)``, at its centre: selecting it in the log view moves the time cursor.

The summary recording of ``contact-viewer evaluate`` holds what to look at first
(``paths.SUMMARY_REVIEW``: notes, trials ranked by errors, the most confident errors with
their ``--at`` commands), the tables (:data:`SUMMARY_REPORT`), the confusion matrices as
pictures (:data:`SUMMARY_CONFUSION`, :data:`SUMMARY_BINARY_CONFUSION`) and the map of the
windows (``paths.SUMMARY_MAP``), under ``paths.MODEL_ROOT``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

from blueprints import paths
from contact_viewer.segments.classes import CLASS_COLORS
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WindowRule
from contact_viewer.units import span_text
from contact_viewer.viewer import log, strip

if TYPE_CHECKING:
    import rerun.blueprint as rrb

    from contact_viewer.model.bagpass import BagPredictions
    from contact_viewer.model.base import Model
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.report import EvaluationReport
    from contact_viewer.model.window_map import WindowMap
    from contact_viewer.session.bag_session import BagSession

ERROR_COLOR = (229, 57, 53)

SUMMARY_CONFUSION = paths.SUMMARY_CONFUSION
SUMMARY_BINARY_CONFUSION = paths.SUMMARY_BINARY_CONFUSION
SUMMARY_REPORT = paths.SUMMARY_REPORT


@dataclass(frozen=True)
class ModelHook:
    """What a command needs to add a model's predictions to a bag's recording.

    Attributes:
        model: the loaded model.
        cache: prediction cache (None: none).
        stride_s: hop between windows, seconds; None = the model's.
        window_rule: which windows get a truth (``majority`` or ``inside``).
    """

    model: Model
    cache: ModelCache | None = None
    stride_s: float | None = None
    window_rule: WindowRule = DEFAULT_WINDOW_RULE

    @property
    def title(self) -> str:
        """The model's name as the summaries give it (``model.report.model_title``)."""
        from contact_viewer.model.report import describe_model, model_title

        return model_title(describe_model(self.model, stride_s=self.stride_s))


def prediction_segments(result: BagPredictions, *, errors: bool = False) -> list[Segment]:
    """The predicted-class lane: one slot per window, equal neighbours merged; with
    ``errors``, the error lane: only the misclassified windows' slots, labelled
    ``truth -> prediction``.

    Times are seconds from the bag's first message (as ``log.state_changes`` expects).
    """
    if not result.windows:
        return []
    wrong = result.errors() if errors else None
    w0 = result.windows[0]
    length = w0.end_s - w0.start_s
    stride = (result.windows[1].start_s - w0.start_s) if len(result.windows) > 1 else length
    half = min(stride, length) / 2
    out: list[Segment] = []
    for i, (w, label) in enumerate(zip(result.windows, result.predicted, strict=True)):
        if wrong is not None:
            if not wrong[i]:
                continue
            label = error_state(str(result.truth[i]), label)
        a = result.timebase.audio_s_to_s(w.center_s - half)
        b = result.timebase.audio_s_to_s(w.center_s + half)
        if out and out[-1].label == label and abs(out[-1].end_s - a) < 1e-9:
            out[-1] = Segment(out[-1].start_s, b, True, label, "auto")
        else:
            out.append(Segment(a, b, True, label, "auto"))
    return out


def error_state(truth: str, prediction: str) -> str:
    """The error lane's state of a window whose truth is ``truth``: ``leaf -> twig``."""
    return f"{truth} -> {prediction}"


def error_text(truth: str, prediction: str, confidence: float, start_s: float, end_s: float
               ) -> str:
    """The text-log entry of one misclassified window (times: seconds from the bag's start)."""
    return (f"{truth} -> {prediction} (confidence {confidence:.2f}), window "
            f"{span_text(start_s, end_s)}")


def log_predictions(rec: rr.RecordingStream, result: BagPredictions) -> None:
    """Log one bag's predictions (see the module docstring for the entities).

    Meant for a recording that holds no predictions yet (one per bag and model): nothing is
    cleared first, so a Clear row never lands among the windows.
    """
    classes = result.classes
    centres = result.centres_ns()
    probs = result.predictions.probabilities
    for c in classes:
        rec.log(paths.model_probability(c), rr.SeriesLines(
            names=f"P({c})", colors=CLASS_COLORS.get(c, log.UNKNOWN_COLOR), widths=1.5),
            static=True)
    rec.log(paths.MODEL_ERRORS, rr.SeriesPoints(names="misclassified (confidence)",
                                                colors=ERROR_COLOR, markers="cross",
                                                marker_sizes=8.0), static=True)
    pairs = [error_state(t, p) for t in classes for p in classes if t != p]
    rec.log(paths.MODEL_ERROR_LANE, rr.StateConfiguration(
        values=pairs, labels=pairs, colors=[ERROR_COLOR] * len(pairs)),
        static=True)
    if not len(result):
        return
    start = result.timebase.start_ns
    index = log.timestamps(centres, start)
    for j, c in enumerate(classes):
        rec.send_columns(paths.model_probability(c), indexes=index,
                         columns=rr.Scalars.columns(scalars=probs[:, j].astype(np.float64)))
    times, states = log.state_changes(prediction_segments(result), result.timebase)
    rec.send_columns(paths.MODEL_PREDICTION, indexes=log.timestamps(times, start),
                     columns=rr.StateChange.columns(state=states))
    _log_on_strip(rec, result, times, states)
    wrong = result.errors()
    if not wrong.any():
        return
    conf = result.predictions.confidence
    pred = result.predicted
    idx = np.flatnonzero(wrong)
    times, states = log.state_changes(prediction_segments(result, errors=True), result.timebase)
    rec.send_columns(paths.MODEL_ERROR_LANE, indexes=log.timestamps(times, start),
                     columns=rr.StateChange.columns(state=states))
    errors_lane = paths.strip_lane(paths.MODEL_ERROR_LANE)
    strip.log_lane(rec, errors_lane, times, states, start, level=strip.LANE_LEVELS[errors_lane],
                   name="errors", palette=dict.fromkeys(pairs, ERROR_COLOR))
    rec.send_columns(paths.STRIP_ERRORS, indexes=log.timestamps(centres[idx], start),
                     columns=rr.Scalars.columns(scalars=strip.to_band(
                         conf[idx], strip.PROBABILITY_BAND, 1.0)))
    rec.send_columns(paths.MODEL_ERRORS, indexes=log.timestamps(centres[idx], start),
                     columns=rr.Scalars.columns(scalars=conf[idx].astype(np.float64)))
    texts = []
    for i in idx.tolist():
        truth = result.truth[i]
        assert truth is not None
        texts.append(error_text(truth, pred[i], float(conf[i]), *result.span_s(i)))
    rec.send_columns(paths.MODEL_ERROR_EVENTS, indexes=log.timestamps(centres[idx], start),
                     columns=rr.TextLog.columns(text=texts, level=["WARN"] * len(texts)))


def _log_on_strip(rec: rr.RecordingStream, result: BagPredictions, times: list[int],
                  states: list[str]) -> None:
    """The prediction lane, the probabilities and the error markers' style on the aligned
    strip (``viewer.strip``: the probabilities 0-1 over ``PROBABILITY_BAND``)."""
    start = result.timebase.start_ns
    lane = paths.strip_lane(paths.MODEL_PREDICTION)
    strip.log_lane(rec, lane, times, states, start, level=strip.LANE_LEVELS[lane],
                   name="prediction")
    index = log.timestamps(result.centres_ns(), start)
    for j, c in enumerate(result.classes):
        entity = paths.strip_probability(c)
        rec.log(entity, rr.SeriesLines(names=f"P({c})", colors=CLASS_COLORS.get(
            c, log.UNKNOWN_COLOR), widths=1.5), static=True)
        rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=strip.to_band(
            result.predictions.probabilities[:, j], strip.PROBABILITY_BAND, 1.0)))
    rec.log(paths.STRIP_ERRORS, rr.SeriesPoints(names="misclassified (confidence)",
                                                colors=ERROR_COLOR, markers="cross",
                                                marker_sizes=8.0), static=True)


def log_model_pass(rec: rr.RecordingStream, session: BagSession, hook: ModelHook
                   ) -> BagPredictions:
    """Predict a bag session's windows and log the predictions into ``rec`` (the recording
    ``viewer.bag_view.log_session`` logged the session into).

    The bag is not read again; camera frames are read (one more pass) only for a model that
    uses images and only when its predictions are not cached. The truth is the intervals the
    view shows (``session.segments``); the predictions are attached to the session.
    """
    from contact_viewer.model.bagpass import predict_session

    result = predict_session(session, hook.model, cache=hook.cache, stride_s=hook.stride_s,
                             window_rule=hook.window_rule)
    log_predictions(rec, result)
    return result


def summary_blueprint(report: EvaluationReport | None = None) -> rrb.Blueprint:
    """The summary recording's layout (kept with every other layout in ``blueprints``),
    its map framed on the report's windows (:func:`map_bounds`)."""
    import blueprints

    wmap = None if report is None else report.window_map
    return blueprints.evaluation_summary(None if wmap is None else map_bounds(wmap))


def map_bounds(wmap: WindowMap, margin: float = 0.08) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) around every point of the map as :func:`log_window_map` logs it (y
    flipped), ``margin`` of the extent added on each side."""
    xy = wmap.xy.copy()
    xy[:, 1] *= -1.0
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = np.maximum((hi - lo) * margin, 1e-6)
    return (float(lo[0] - pad[0]), float(hi[0] + pad[0]), float(lo[1] - pad[1]),
            float(hi[1] + pad[1]))


def log_summary(rec: rr.RecordingStream, report: EvaluationReport) -> None:
    """Log the evaluation summary: what to look at first and the tables (Markdown), the
    confusion matrices (pictures) and the map of the windows (:func:`log_window_map`)."""
    from contact_viewer.model.report import confusion_picture
    from contact_viewer.model.summary import review_markdown, tables_markdown

    m = report.metrics
    rec.log(paths.SUMMARY_REVIEW, rr.TextDocument(review_markdown(report),
                                                  media_type=rr.MediaType.MARKDOWN), static=True)
    rec.log(SUMMARY_CONFUSION, rr.Image(confusion_picture(
        m.confusion, m.classes, title="confusion (windows; rows truth)")), static=True)
    rec.log(SUMMARY_BINARY_CONFUSION, rr.Image(confusion_picture(
        m.binary.confusion, ("contact", "no_contact"), title="binary confusion (windows)")),
        static=True)
    rec.log(SUMMARY_REPORT, rr.TextDocument(tables_markdown(report),
                                            media_type=rr.MediaType.MARKDOWN), static=True)
    if report.window_map is not None:
        log_window_map(rec, report.window_map, report.model.get("directory"))


def log_window_map(rec: rr.RecordingStream, wmap: WindowMap, model_dir: str | None) -> None:
    """The windows as points (``paths.SUMMARY_MAP_WINDOWS``, the truth's colour, grey when
    unlabelled), each labelled with its bag, time and classes; under each error a larger
    ring of the error colour (``paths.SUMMARY_MAP_ERRORS``) labelled with the command that
    opens it. The y axis is flipped (image coordinates grow downwards)."""
    from contact_viewer.model.report import open_command

    xy = wmap.xy.copy()
    xy[:, 1] *= -1.0
    span = float(np.ptp(xy, axis=0).max()) if len(xy) else 1.0
    radius = max(span, 1e-9) / 150
    colors = [CLASS_COLORS.get(t, log.UNKNOWN_COLOR) if t is not None else log.UNKNOWN_COLOR
              for t in wmap.truth]
    labels = [f"{Path(b).name} @ {t:.2f} s: {truth or 'unlabelled'} -> {pred}"
              for b, t, truth, pred in zip(wmap.bags, wmap.t_s, wmap.truth, wmap.prediction,
                                           strict=True)]
    rec.log(paths.SUMMARY_MAP_WINDOWS, rr.Points2D(xy, colors=colors, radii=radius,
                                                   labels=labels, show_labels=False,
                                                   draw_order=2.0), static=True)
    wrong = np.flatnonzero(wmap.errors)
    if len(wrong):
        rec.log(paths.SUMMARY_MAP_ERRORS, rr.Points2D(
            xy[wrong], colors=ERROR_COLOR, radii=radius * 2.2, show_labels=False,
            labels=[f"{labels[i]} ({wmap.confidence[i]:.2f}): "
                    f"{open_command(wmap.bags[i], model_dir, float(wmap.t_s[i]))}"
                    for i in wrong.tolist()], draw_order=1.0), static=True)

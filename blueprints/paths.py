"""Every Rerun entity path and timeline name the project logs to, in one place.

The entity table of docs/entity-layout.md is this module. The layouts (this package) name the
entities the viewer (``contact_viewer.viewer``) logs to, so the names live here, beside the
layouts: the viewer imports ``blueprints``, ``blueprints`` never imports the viewer. The
logger, the model pass, the layouts and the tests all take their paths from here.
"""

from __future__ import annotations

import functools
import re

APP_ID = "contact_viewer"
#: The bag's wall clock (a timestamp timeline: bag nanoseconds).
TIMELINE = "bag_time"
#: Seconds from the bag's start (its first message, ``session.timebase.Timebase.start_ns``): a
#: duration timeline on every entity that has time, the one the layouts show, the same zero
#: as every text (events, label files, ``goto``, evaluate's windows, predictions.csv).
SECONDS_TIMELINE = "bag_seconds"

CAMERA_ROOT = "/camera"

AUDIO_ROOT = "/audio"
AUDIO_WAVEFORM_ROOT = "/audio/waveform"
AUDIO_WAVEFORM = "/audio/waveform/raw"
AUDIO_DENOISED = "/audio/waveform/denoised"
AUDIO_ENVELOPE_ROOT = "/audio/envelope"
AUDIO_ENVELOPE = "/audio/envelope/E"
AUDIO_T_CONTACT = "/audio/envelope/T_contact"
AUDIO_T_NON_CONTACT = "/audio/envelope/T_non_contact"
#: E(t) and the thresholds in dB (``20 log10``): the noise floor and both thresholds in view.
AUDIO_ENVELOPE_DB_ROOT = "/audio/envelope_db"
AUDIO_ENVELOPE_DB = "/audio/envelope_db/E"
AUDIO_T_CONTACT_DB = "/audio/envelope_db/T_contact"
AUDIO_T_NON_CONTACT_DB = "/audio/envelope_db/T_non_contact"
AUDIO_CLIP = "/audio/clip"
MEL_FULL = "/audio/mel/full"
MEL_LIVE = "/audio/mel/live"
#: Frequency labels (2D points with text) beside each spectrogram's rows, and the time cursor
#: (a vertical line) on the whole-bag one.
MEL_FULL_AXIS = "/audio/mel/full/frequency"
MEL_FULL_CURSOR = "/audio/mel/full/cursor"
MEL_LIVE_AXIS = "/audio/mel/live/frequency"
MEL_LIVE_CURSOR = "/audio/mel/live/cursor"

FORCE_ROOT = "/force"
FORCE_XYZ = "/force/force"
TORQUE_XYZ = "/force/torque"
FORCE_MAGNITUDE = "/force/magnitude"

SEGMENTS_ROOT = "/segments"
# The viewer shows lanes by their entity path, in name order: the numbers keep them in the
# order of meaning (truth, prediction, errors, force check, force vs audio).
#: The intervals shown (the label file's, else the automatic ones): the truth the model's
#: predictions are checked against. Manual intervals carry a ``(manual)`` state.
SEGMENTS_AUTO = "/segments/1_truth"
SEGMENTS_FORCE = "/segments/4_force_check"
SEGMENTS_DISAGREEMENT = "/segments/5_force_vs_audio"
EVENTS_ROOT = "/events"
SEGMENT_EVENTS = "/events/segments"

MODEL_ROOT = "/model"
MODEL_PREDICTION = "/segments/2_prediction"
#: The misclassified windows as a lane (``truth -> prediction``), under the prediction lane.
MODEL_ERROR_LANE = "/segments/3_errors"
MODEL_PROBABILITIES = "/model/probability"
MODEL_ERRORS = "/model/errors"
MODEL_ERROR_EVENTS = "/events/model_errors"

#: The summary recording of ``contact-viewer evaluate``.
SUMMARY_ROOT = "/model/summary"
SUMMARY_CONFUSION = "/model/summary/confusion"
SUMMARY_BINARY_CONFUSION = "/model/summary/confusion_binary"
SUMMARY_REPORT = "/model/summary/report"
SUMMARY_REVIEW = "/model/summary/review"
SUMMARY_MAP = "/model/summary/map"
SUMMARY_MAP_WINDOWS = "/model/summary/map/windows"
SUMMARY_MAP_ERRORS = "/model/summary/map/errors"

INFO = "/info"

#: The aligned strip (``contact_viewer.viewer.strip``): the lanes, |F| and the probabilities
#: as series on the envelope's plot, each on its own band above 0 dB.
STRIP_ROOT = "/strip"
STRIP_FORCE = "/strip/force_magnitude"
STRIP_PROBABILITIES = "/strip/probability"
STRIP_ERRORS = "/strip/model_errors"
STRIP_TUNE_LANES = "/strip/generations"


def strip_lane(lane: str) -> str:
    """The strip's copy of a lane: ``/segments/1_truth`` -> ``/strip/1_truth``."""
    return f"{STRIP_ROOT}/{lane.rsplit('/', 1)[-1]}"


def strip_probability(label: str) -> str:
    """The strip's copy of one class probability: ``/strip/probability/leaf``."""
    return f"{STRIP_PROBABILITIES}/{label}"

FORCE_NAMES = ("force_x", "force_y", "force_z")
TORQUE_NAMES = ("torque_x", "torque_y", "torque_z")


@functools.lru_cache(maxsize=256)  # asked for each frame logged
def camera(topic: str) -> str:
    """Entity of a camera topic: ``/camera1/color/image_raw`` -> ``/camera/camera1_color_image_raw``."""
    name = re.sub(r"[^A-Za-z0-9]+", "_", topic).strip("_") or "image"
    return f"{CAMERA_ROOT}/{name}"


def model_probability(label: str) -> str:
    """Series of one class probability."""
    return f"{MODEL_PROBABILITIES}/{label}"


# -- ``contact-viewer tune``: each generation (the state between two changes) on its own
# entities, logged once (``viewer.generations``); the layout shows the current and the
# previous generation and leaves the others out (``blueprints``).
TUNE_THRESHOLDS_ROOT = "/audio/envelope/generations"
#: (``1_``: a generation's lane shows first, where the truth lane is.)
TUNE_LANES_ROOT = "/segments/1_generations"
#: Each generation's events (its intervals' starts and ends), for the events list.
TUNE_EVENTS_ROOT = "/events/generations"
#: The same threshold lines in dB (``20 log10``), for the envelope's dB view.
TUNE_THRESHOLDS_DB_ROOT = "/audio/envelope_db/generations"
#: Threshold entity names below a generation (``T_contact``, ``T_non_contact``).
THRESHOLD_NAMES = ("T_contact", "T_non_contact")


def envelope(smoothing_s: float) -> str:
    """E(t) for one smoothing window (seconds) other than the first: ``/audio/envelope/E_<us>us``."""
    return f"{AUDIO_ENVELOPE}_{round(smoothing_s * 1e6)}us"


def envelope_db(smoothing_s: float) -> str:
    """:func:`envelope` in dB: ``/audio/envelope_db/E_<us>us``."""
    return f"{AUDIO_ENVELOPE_DB}_{round(smoothing_s * 1e6)}us"


def tune_generation_db(number: int) -> str:
    """The thresholds of one tune generation in dB: ``/audio/envelope_db/generations/0007``."""
    return f"{TUNE_THRESHOLDS_DB_ROOT}/{number:04d}"


def tune_threshold_db(number: int, name: str) -> str:
    """One threshold line of a generation in dB: ``/audio/envelope_db/generations/0007/T_contact``."""
    return f"{tune_generation_db(number)}/{name}"


def tune_generation(number: int) -> str:
    """The thresholds of one tune generation: ``/audio/envelope/generations/0007``."""
    return f"{TUNE_THRESHOLDS_ROOT}/{number:04d}"


def tune_threshold(number: int, name: str) -> str:
    """One threshold line of a generation (``name`` one of :data:`THRESHOLD_NAMES`):
    ``/audio/envelope/generations/0007/T_contact``."""
    return f"{tune_generation(number)}/{name}"


def tune_lane(number: int) -> str:
    """The interval lane of one tune generation: ``/segments/generations/0007``."""
    return f"{TUNE_LANES_ROOT}/{number:04d}"


def tune_events(number: int) -> str:
    """The events (interval starts and ends) of one tune generation: ``/events/generations/0007``."""
    return f"{TUNE_EVENTS_ROOT}/{number:04d}"


def strip_tune_lane(number: int) -> str:
    """The strip's copy of a tune generation's lane: ``/strip/generations/0007``."""
    return f"{STRIP_TUNE_LANES}/{number:04d}"


#: (path, what it holds) for the docs/entity-layout.md table (tests/test_readme.py keeps the two
#: in step).
LAYOUT: tuple[tuple[str, str], ...] = (
    (camera("/camera1/color/image_raw"), "camera frames (one entity per camera topic)"),
    (AUDIO_WAVEFORM, "contact-mic waveform, mono mix"),
    (AUDIO_DENOISED, "denoised waveform (when denoising is on)"),
    (AUDIO_ENVELOPE, "smoothed envelope E(t)"),
    (AUDIO_T_CONTACT, "T_contact threshold line"),
    (AUDIO_T_NON_CONTACT, "T_non-contact threshold line"),
    (AUDIO_ENVELOPE_DB, "E(t) in dB (20 log10), with T_contact and T_non_contact beside it"),
    (AUDIO_CLIP, "the audio as a playable WAV asset"),
    (MEL_FULL, "whole-bag mel spectrogram (static image)"),
    (MEL_LIVE, "mel spectrogram of the 2 s around the time cursor"),
    (MEL_FULL_AXIS, "frequency labels of the spectrogram rows (and live/frequency)"),
    (MEL_FULL_CURSOR, "the time cursor on the whole-bag spectrogram (a line; live/cursor)"),
    (FORCE_XYZ, "force x/y/z (N)"),
    (TORQUE_XYZ, "torque x/y/z (N m)"),
    (FORCE_MAGNITUDE, "|F| (N)"),
    (SEGMENTS_AUTO, "the intervals (truth) as a state lane, by class; manual ones marked"),
    (SEGMENT_EVENTS, "text log: one entry per interval start and end"),
    (strip_lane(SEGMENTS_AUTO), "the truth lane on the aligned strip (and 4_force_check, ...)"),
    (STRIP_FORCE, "|F| scaled onto its band of the aligned strip"),
    (INFO, "file, topics, rates, parameters, warnings"),
)

#: What ``contact-viewer tune`` adds (``<g>``: the generation, 4 digits).
TUNE_LAYOUT: tuple[tuple[str, str], ...] = (
    (f"{TUNE_THRESHOLDS_ROOT}/<g>/T_contact", "T_contact of generation g (tune)"),
    (f"{TUNE_THRESHOLDS_ROOT}/<g>/T_non_contact", "T_non-contact of generation g (tune)"),
    (f"{TUNE_LANES_ROOT}/<g>", "the intervals of generation g as a state lane (tune)"),
    (f"{STRIP_TUNE_LANES}/<g>", "the same lane on the aligned strip (tune)"),
    (f"{TUNE_EVENTS_ROOT}/<g>", "text log: the intervals of generation g, start and end (tune)"),
    (f"{AUDIO_ENVELOPE}_<us>us", "E(t) for another smoothing window (tune)"),
    (f"{TUNE_THRESHOLDS_DB_ROOT}/<g>/T_contact", "the thresholds of generation g in dB (tune)"),
    (f"{AUDIO_ENVELOPE_DB}_<us>us", "E(t) in dB for another smoothing window (tune)"),
)

#: What ``--model`` and ``contact-viewer evaluate`` add.
MODEL_LAYOUT: tuple[tuple[str, str], ...] = (
    (MODEL_PREDICTION, "predicted class per window (with --model), under the truth lane"),
    (MODEL_ERROR_LANE, "misclassified windows as a lane (truth -> prediction)"),
    (model_probability("leaf"), "class probabilities per window, one series per class"),
    (MODEL_ERRORS, "a marker (confidence) at each window where prediction and truth differ"),
    (STRIP_PROBABILITIES + "/<class>", "the probabilities on their band of the aligned strip"),
    (MODEL_ERROR_EVENTS, "text log: truth -> prediction (confidence) per misclassified window"),
    (SUMMARY_CONFUSION, "evaluate's summary: confusion matrix picture (and _binary)"),
    (SUMMARY_REPORT, "evaluate's summary: Tables I and II, per class, confusion, errors by kind"),
    (SUMMARY_REVIEW, "evaluate's summary: notes, trials ranked by errors, confident errors with "
                     "their --at commands"),
    (SUMMARY_MAP_WINDOWS, "evaluate's summary: every window on 2 principal components of its "
                          "features, coloured by truth (_errors: where the prediction differs)"),
)

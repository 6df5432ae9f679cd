"""Contact / non-contact segmentation of the contact-mic envelope (the paper's equations), and
what is built on the intervals.

``segment``: the paper's thresholds on the smoothed envelope (``segment_audio``);
``resegment``: segmenting again from a cached envelope when only thresholds change (tune,
annotate); ``params``: the parameters and presets; ``classes``: the contact classes and a bag's
class from its file name; ``intervals``: interval algebra; ``force``: contact from the
force-torque magnitude and where it disagrees with the audio; ``windows``: fixed-length windows
with their truth for the model.
"""

from contact_viewer.segments.classes import CLASSES, class_from_filename
from contact_viewer.segments.force import Disagreement, disagreement, force_contact, force_magnitude
from contact_viewer.segments.intervals import merge_gaps, subtract_intervals, union_intervals
from contact_viewer.segments.params import PRESETS, SegmentationParams, preset
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES, Window, plan_windows

__all__ = [
    "CLASSES",
    "DEFAULT_WINDOW_RULE",
    "PRESETS",
    "WINDOW_RULES",
    "Disagreement",
    "Segment",
    "SegmentationParams",
    "SegmentationResult",
    "Window",
    "class_from_filename",
    "disagreement",
    "force_contact",
    "force_magnitude",
    "merge_gaps",
    "plan_windows",
    "preset",
    "segment_audio",
    "subtract_intervals",
    "union_intervals",
]

"""Contact / non-contact segmentation of the contact-mic envelope (the paper's equations)."""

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

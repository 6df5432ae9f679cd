"""Contact / non-contact segmentation of the contact-mic envelope (the paper's equations)."""

from contact_viewer.segments.classes import CLASSES, class_from_filename
from contact_viewer.segments.params import PRESETS, SegmentationParams, preset
from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio

__all__ = [
    "CLASSES",
    "PRESETS",
    "Segment",
    "SegmentationParams",
    "SegmentationResult",
    "class_from_filename",
    "preset",
    "segment_audio",
]

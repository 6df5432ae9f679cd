"""Decoded streams of a bag: audio, camera frames, force-torque, as numpy arrays with int64 ns times.

``read.read_bag`` reads them in one pass (``options.ReadOptions``: topics, the audio format to
assume when the recorder gives none, clock and stamp), into a ``types.BagData``. ``audio`` and
``audio_input`` turn each recorder's audio messages into one stream (formats, decoding, the
time of sample 0), ``camera`` turns camera messages into frames (one at a time, or a ROS 1
chunk's compressed ones at once), ``images`` / ``frames`` decode camera frames, ``raw`` / ``rawmsg`` read
fields from raw message bytes by their definitions, ``reading_check`` checks the reading at
the first seconds and ``diagnose`` tells a coding from its bytes; ``summary`` is what ``info``
prints.
"""

from contact_viewer.lazy import lazy_names
from contact_viewer.streams.types import AudioStream, BagData, ImageFrame, TopicStats, WrenchStream

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.streams.audio import AudioFormat
    from contact_viewer.streams.frames import frame_jpeg, frame_rgb
    from contact_viewer.streams.options import ReadOptions
    from contact_viewer.streams.read import read_bag
    from contact_viewer.streams.summary import bag_summary, format_summary
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.streams.audio": ("AudioFormat",),
        "contact_viewer.streams.frames": ("frame_jpeg", "frame_rgb"),
        "contact_viewer.streams.options": ("ReadOptions",),
        "contact_viewer.streams.read": ("read_bag",),
        "contact_viewer.streams.summary": ("bag_summary", "format_summary"),
    })

__all__ = [
    "AudioFormat",
    "AudioStream",
    "BagData",
    "ImageFrame",
    "ReadOptions",
    "TopicStats",
    "WrenchStream",
    "bag_summary",
    "format_summary",
    "frame_jpeg",
    "frame_rgb",
    "read_bag",
]

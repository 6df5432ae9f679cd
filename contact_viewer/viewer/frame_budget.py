"""Camera frames thinned to a byte budget for a live viewer.

A viewer holds every frame it is sent, decoded-image caches besides: a headless viewer of
``tune`` sent a 30-min JPEG take (54,000 frames, 2.3 GB) held 5.0 GB. A saved recording
gets every frame; a live viewer gets, for a take whose frames would pass
:data:`LIVE_FRAME_BUDGET_BYTES`, frames spread evenly over the take up to that many bytes
(the 30-min take: about one frame in nine, 3.5 fps), and every frame of a shorter one.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from contact_viewer.streams.types import EncodedFrames, ImageFrame
from contact_viewer.units import NS_PER_S

#: JPEG bytes a live viewer is sent over a whole take (its cameras together): 256 MiB, about
#: 3.5 min of a 640x480 30 fps camera at full rate.
LIVE_FRAME_BUDGET_BYTES = 256 << 20
#: A raw frame's compressed size, as a fraction of its pixels' bytes, for frames compressed
#: after the budget's choice: JPEG at quality 85 of the synthetic 640x480 scene is 1/26 of
#: it; a real camera's more detailed images compress less, and erring high sends fewer.
_RAW_TO_JPEG = 1 / 15


def frame_bytes(frame: ImageFrame, *, raw: bool = False) -> int:
    """What ``frame`` costs a viewer, bytes: its encoded bytes, or for decoded pixels their
    size compressed (``raw``: logged uncompressed, their whole size)."""
    if frame.encoded is not None:
        return len(frame.encoded)
    size = 0 if frame.pixels is None else int(frame.pixels.nbytes)
    return size if raw or frame.color_model == "depth" else int(size * _RAW_TO_JPEG)


class FrameBudget:
    """Decides which frames go to a live viewer: a camera topic's frame at bag time ``t``
    goes while what the topic sent so far is under its share of ``budget_bytes`` times the
    fraction of the take that passed (``(t - start) / duration``), and is left out
    otherwise. So a take whose frames fit is sent whole, and a longer one at an even rate,
    never the budget's worth of its first minutes; a topic sends at most its share and one
    frame. The first frame of each topic always goes.

    Args:
        budget_bytes: bytes over the whole take, all topics together.
        start_ns: the bag's start, ns.
        duration_s: the take's length, seconds (0: every frame goes, within the budget).
        topics: the camera topics sharing it.
        raw: frames are logged uncompressed (:func:`frame_bytes`).
    """

    def __init__(self, budget_bytes: int, start_ns: int, duration_s: float, *,
                 topics: int = 1, raw: bool = False) -> None:
        self.budget_bytes = budget_bytes
        self.share = budget_bytes / max(1, topics)
        self.start_ns = start_ns
        self.duration_s = duration_s
        self.raw = raw
        self.seen = 0
        self.kept = 0
        self._sent: defaultdict[str, int] = defaultdict(int)

    def admits(self, frame: ImageFrame) -> bool:
        """Whether ``frame`` goes to the viewer (counted in :attr:`kept` when it does)."""
        return self.admits_at(frame.topic, frame.t_ns, frame_bytes(frame, raw=self.raw))

    def admits_at(self, topic: str, t_ns: int, size: int) -> bool:
        """Whether a frame of ``topic`` at bag time ``t_ns`` costing ``size`` bytes
        (:func:`frame_bytes`) goes to the viewer (counted in :attr:`kept` when it does)."""
        self.seen += 1
        sent = self._sent[topic]
        elapsed_s = (t_ns - self.start_ns) / NS_PER_S
        part = min(1.0, max(0.0, elapsed_s / self.duration_s)) if self.duration_s > 0 else 1.0
        if sent and sent >= self.share * part:
            return False
        self._sent[topic] = sent + size
        self.kept += 1
        return True

    def admitted(self, frames: EncodedFrames) -> EncodedFrames:
        """Those of a chunk's compressed ``frames`` that go (:meth:`admits_at`, in order)."""
        pictures = frames.pictures
        keep = np.array([self.admits_at(frames.topic, t, size) for t, size in zip(
            pictures.times.tolist(), pictures.sizes.tolist(), strict=True)], bool)
        return frames if keep.all() else frames.select(keep)

    @property
    def thinned(self) -> bool:
        """True once a frame was left out."""
        return self.kept < self.seen

    def describe(self) -> str:
        """What was sent, for the user: all frames, or how many of how many and why."""
        if not self.thinned:
            return f"all {self.kept} logged"
        every = self.seen / max(1, self.kept)
        return (f"{self.kept} of {self.seen} logged (about 1 in {every:.0f}: a live viewer "
                f"is sent {self.budget_bytes / 2**20:.3g} MiB of frames spread over the "
                "take; a saved recording keeps every frame)")

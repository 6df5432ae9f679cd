"""The live viewer's time cursor, read and moved through a ``ViewerClient``.

``contact-viewer tune`` edits intervals where the user put the cursor in the viewer.
Times here are seconds from the bag's first message: the ``bag_seconds`` timeline's values
(``paths.SECONDS_TIMELINE``, the one the layouts show). A cursor on ``bag_time`` (the wall
clock) is read too, converted by the bag's timebase; :meth:`ViewerCursor.seek` moves the
cursor on ``bag_seconds``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from blueprints import paths
from contact_viewer.session.timebase import Timebase
from contact_viewer.units import NS_PER_S

if TYPE_CHECKING:
    from rerun.experimental import ViewerClient


class ViewerCursor:
    """The viewer's time cursor (``bag_seconds`` or ``bag_time``) for one recording, via a
    ``ViewerClient``.

    Args:
        client: a connected ``rerun.experimental.ViewerClient``.
        recording_id: the recording's id (``rec.get_recording_id()``).
        timebase: the bag's; cursor times are seconds from its first message.
    """

    def __init__(self, client: ViewerClient, recording_id: str, timebase: Timebase) -> None:
        self.client = client
        self.recording_id = recording_id
        self.timebase = timebase
        self.store_id: str | None = None
        self.last_error: str | None = None

    def _recording(self) -> Any | None:
        try:
            state = self.client.get_state()
        except Exception as err:  # the viewer was closed, or does not answer
            self.last_error = f"viewer not reachable: {err}"
            return None
        self.last_error = None
        for rec in state.recordings:
            if rec.store_id == self.store_id or str(rec.store_id).endswith(
                    f":{self.recording_id}"):
                self.store_id = rec.store_id
                return rec
        return None

    def wait_for_recording(self, timeout_s: float = 10.0) -> bool:
        """Wait until the viewer lists the recording; False after ``timeout_s`` seconds."""
        deadline = time.monotonic() + timeout_s
        while True:
            if self._recording() is not None:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)

    def time_s(self) -> float | None:
        """The cursor in seconds from the bag's first message, or None (no viewer, other
        timeline, no cursor yet)."""
        rec = self._recording()
        if rec is None or rec.current_time is None:
            return None
        if rec.current_timeline == paths.SECONDS_TIMELINE:
            return int(rec.current_time) / NS_PER_S
        if rec.current_timeline == paths.TIMELINE:
            return self.timebase.to_s(int(rec.current_time))
        return None

    def seek(self, t_s: float, *, timeout_s: float = 2.0) -> bool:
        """Pause the cursor at ``t_s`` seconds on the ``bag_seconds`` timeline; True once the viewer
        reports it there."""
        target = round(t_s * NS_PER_S)
        try:
            self.client.set_time(paths.SECONDS_TIMELINE, duration=np.timedelta64(target, "ns"),
                                 play_state="paused", recording=self.store_id)
        except Exception as err:
            self.last_error = f"viewer not reachable: {err}"
            return False
        deadline = time.monotonic() + timeout_s
        while True:
            rec = self._recording()
            if rec is not None and rec.current_timeline == paths.SECONDS_TIMELINE and (
                    rec.current_time == target):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)


def seek_viewer(url: str, recording_id: str, timebase: Timebase, t_s: float, *,
                timeout_s: float = 10.0) -> str | None:
    """Pause the viewer at ``url`` at ``t_s`` seconds (``bag_seconds``) in the recording
    ``recording_id``, once it lists it; None when it reports the cursor there, else why not
    (a sentence for a warning)."""
    from rerun.experimental import ViewerClient

    try:
        client = ViewerClient.connect(url)
    except Exception as err:  # an older viewer, or none there any more
        return f"the viewer at {url} takes no time control ({err})"
    cursor = ViewerCursor(client, recording_id, timebase)
    if not cursor.wait_for_recording(timeout_s):
        return cursor.last_error or f"the viewer at {url} did not list the recording in " \
            f"{timeout_s:g} s"
    if not cursor.seek(t_s):
        return cursor.last_error or f"the viewer at {url} did not move its cursor to " \
            f"{t_s:g} s"
    return None

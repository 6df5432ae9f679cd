"""``contact-viewer BAG --at T``: the recording opens with the time cursor at T seconds on
``bag_seconds``, read back from the real viewer, headless: a saved .rrd opened later (its
blueprint holds the cursor there; the same bag saved without ``--at`` opens at its start),
and a running viewer the command reaches (``--connect``), which it pauses at T.

Needs a Vulkan driver (Mesa's lavapipe); skips without one unless
``CONTACT_VIEWER_REQUIRE_VIEWER=1``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import pytest
from viewer_harness import HeadlessViewer, vulkan_missing

from blueprints import paths
from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, view_bags
from contact_viewer.errors import ConfigError
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S

pytestmark = pytest.mark.skipif(
    vulkan_missing() is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot run: {vulkan_missing()}")

AT_S = 3.25


def _cursors(viewer: HeadlessViewer, want: int, timeout_s: float = 30.0) -> dict[str, Any]:
    """Recording id -> (timeline, time) once ``want`` recordings report a cursor and it has
    held still for a second."""
    deadline = time.monotonic() + timeout_s
    last: dict[str, Any] = {}
    steady_since = time.monotonic()
    while time.monotonic() < deadline:
        state = viewer.client.get_state()
        now = {str(r.store_id).rsplit(":", 1)[-1]: (r.current_timeline, r.current_time)
               for r in state.recordings if r.current_time is not None}
        if now != last:
            last, steady_since = now, time.monotonic()
        elif len(now) >= want and time.monotonic() - steady_since > 1.0:
            return now
        time.sleep(0.1)
    raise AssertionError(f"cursors never settled: {last}\n{viewer.log_tail()}")


def test_a_saved_recording_opens_at_the_time(ros1_bag: BagTruth, tmp_path: Path) -> None:
    at = tmp_path / "at.rrd"
    plain = tmp_path / "plain.rrd"
    view_bags([ros1_bag.path], ViewCommandSettings(output=ViewerOutput(save=at), at_s=AT_S))
    view_bags([ros1_bag.path], ViewCommandSettings(output=ViewerOutput(save=plain)))
    recording = fingerprint(ros1_bag.path).recording_id
    with HeadlessViewer([at], timeout_s=90) as viewer:
        assert _cursors(viewer, 1)[recording] == (paths.SECONDS_TIMELINE,
                                                  round(AT_S * NS_PER_S))
    with HeadlessViewer([plain], timeout_s=90) as viewer:
        assert _cursors(viewer, 1)[recording][1] != round(AT_S * NS_PER_S)


def test_a_running_viewer_is_paused_at_the_time(ros1_bag: BagTruth, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    with HeadlessViewer([], timeout_s=90) as viewer:
        url = f"rerun+http://127.0.0.1:{viewer.port}/proxy"
        assert main([str(ros1_bag.path), "--connect", url, "--at", "1.5"]) == 0
        assert "--at" not in capsys.readouterr().err  # no warning: the viewer took it
        state = viewer.client.get_state()
        [rec] = [r for r in state.recordings
                 if str(r.store_id).endswith(fingerprint(ros1_bag.path).recording_id)]
        assert (rec.current_timeline, rec.current_time) == (paths.SECONDS_TIMELINE,
                                                            round(1.5 * NS_PER_S))


def test_at_outside_the_bag_is_a_warning_and_nan_an_error(ros1_bag: BagTruth, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    assert main([str(ros1_bag.path), "--save", str(tmp_path / "x.rrd"), "--at", "999"]) == 0
    assert "--at 999 s is outside the bag" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="finite"):
        ViewCommandSettings(at_s=float("nan"))

"""A real bag, through ``contact-viewer BAG --save x.rrd``, opened in the real headless viewer.

The recording's embedded default blueprint is the layout in use; the time cursor is put in
the middle of a planted contact; every view of the layout must be there with no problem
reported, and the screenshot must show data. (The steps are those of ``capture_recording``,
on one viewer, so that the views' reports can be read after each screenshot too.)
Set ``CONTACT_VIEWER_SHOTS=<dir>`` to keep the PNG. Needs a Vulkan driver (Mesa's
lavapipe); skips without one unless ``CONTACT_VIEWER_REQUIRE_VIEWER=1`` (as in CI).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from child_env import headless_env
from viewer_harness import (
    HeadlessViewer,
    LoadedRecording,
    looks_rendered,
    vulkan_missing,
)

from blueprints import paths
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S

_MISSING = vulkan_missing()
pytestmark = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)

SIZE = (1600, 1000)
#: What a machine without a sound card makes the audio view report (and log): environmental,
#: not a problem of the recording. Any other view report fails the test.
NO_SOUND_CARD = ("audio: warning: No audio output device available",)



def _shots_dir(tmp_path: Path) -> Path:
    keep = os.environ.get("CONTACT_VIEWER_SHOTS")
    if not keep:
        return tmp_path
    Path(keep).mkdir(parents=True, exist_ok=True)
    return Path(keep)


def _blueprint_views(item: Any) -> Iterator[str]:
    """Names of every view in a blueprint's container tree."""
    import rerun.blueprint as rrb

    if isinstance(item, rrb.View):
        yield str(item.name)
    elif isinstance(item, rrb.Container):
        for child in item.contents:
            yield from _blueprint_views(child)


@dataclass
class Session:
    """What one headless viewer showed of the CLI's recording of ``ros1_bag``."""

    loaded: LoadedRecording
    cursor: int | None
    png: Path
    #: view reports after drawing at the cursor in the contact, and at the timeline's start.
    reports_in_contact: list[str]
    reports_at_start: list[str]
    logged: list[str]


def _reports(viewer: HeadlessViewer) -> list[str]:
    return [f"{v.name}: {r.severity}: {r.summary}"
            for v in viewer.client.get_state().views for r in v.reports]


@pytest.fixture(scope="module")
def session(ros1_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Session:
    """``contact-viewer BAG --save x.rrd``, opened in one headless viewer and looked at twice.

    The steps of ``capture_recording`` (load, pause, screenshot, logs) on one viewer, plus the
    views' reports after each screenshot: capture_recording samples them once loaded, before
    any seek, and a view may only complain once it draws at a given time.
    """
    tmp = tmp_path_factory.mktemp("real_bag_viewer")
    rrd = tmp / "x.rrd"
    cli = Path(sys.executable).with_name("contact-viewer")
    env = headless_env()
    proc = subprocess.run([str(cli), str(ros1_bag.path), "--save", str(rrd)], capture_output=True,
                          text=True, timeout=120, env=env, check=False)
    assert proc.returncode == 0, proc.stderr

    start_s, end_s = ros1_bag.contacts_s[0]
    png = _shots_dir(tmp) / "real_bag_in_contact.png"
    with HeadlessViewer([rrd], size=SIZE, timeout_s=90) as viewer:
        loaded = viewer.wait_loaded()
        # Cursor in the middle of the first planted contact (seconds after the timeline's
        # start, which is the bag's first message: the first wrench sample).
        cursor = viewer.pause_at(loaded, paths.TIMELINE, (start_s + end_s) / 2)
        viewer.screenshot(png)
        in_contact = _reports(viewer)
        viewer.pause_at(loaded, paths.TIMELINE, 0.0)
        viewer.screenshot(tmp / "at_start.png")
        at_start = _reports(viewer)
        logged = [f"{e.level} {e.target}: {e.message}" for e in viewer.client.get_logs()
                  if e.level in ("WARN", "ERROR")]
    return Session(loaded, cursor, png, in_contact, at_start, logged)


def _problems(reports: list[str]) -> list[str]:
    return [r for r in reports if r not in NO_SOUND_CARD]


def test_cli_recording_of_a_bag_renders_in_the_viewer(session: Session,
                                                      ros1_bag: BagTruth) -> None:
    import blueprints

    assert ros1_bag.image_topic is not None
    _, first, last = session.loaded.timelines[paths.TIMELINE]
    assert first == ros1_bag.start_ns
    assert last is not None and last >= ros1_bag.end_ns
    start_s, end_s = ros1_bag.contacts_s[0]
    assert session.cursor == ros1_bag.start_ns + round((start_s + end_s) / 2 * NS_PER_S)

    # The layout in use is the CLI's default blueprint for this bag's camera, all of it.
    expected = blueprints.build("default", [paths.camera(ros1_bag.image_topic)])
    wanted = sorted(_blueprint_views(expected.root_container))
    shown = sorted(name for _, name in session.loaded.views)
    assert shown == wanted, (shown, wanted)
    # No view reports a problem once drawn in the contact (the timeline start: next test).
    assert _problems(session.reports_in_contact) == [], session.reports_in_contact
    errors = [w for w in session.logged if w.startswith("ERROR")]
    assert errors == [], errors

    ok, reason = looks_rendered(session.png)
    assert ok, reason


def test_no_view_errs_at_the_timeline_start(session: Session) -> None:
    assert _problems(session.reports_at_start) == [], session.reports_at_start

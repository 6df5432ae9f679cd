"""The annotate page driven in a real browser (Debian's chromium, through its chromedriver),
as a user would: the time cursor moved, a threshold slider dragged, split and relabel
clicked, one undo (tune's key u), save; then the label file read back and the viewer's
pixels checked.

The browser: ``tests/support/page_driver.py`` (headless chromium, SwiftShader WebGL).
"""

from __future__ import annotations

import io
import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from annotate_harness import Annotate
from page_driver import needs_browser, page, screenshot_png, start_chromium, wait
from PIL import Image

from blueprints import paths
from contact_viewer.synthetic import BagTruth


@pytest.fixture
def browser() -> Iterator[Any]:
    driver = start_chromium(1600, 1000)
    try:
        yield driver
    finally:
        driver.quit()


_wait = wait
_page = page


def _events(driver: Any) -> str:
    """The viewer's last events and the page's cursor, for a failure's message."""
    return json.dumps(_page(driver, "{cursor_s: window.annotatePage.cursor_s, "
                                    "timeline: window.annotatePage.timeline, "
                                    "events: window.annotatePage.events.slice(-6)}"))


def _click(driver: Any, css: str, generation_before: int | None = None) -> dict[str, Any]:
    """Click ``css``; wait until the page has the server's answer (a new message)."""
    from selenium.webdriver.common.by import By

    before = _page(driver, "window.annotatePage.answers")
    driver.find_element(By.CSS_SELECTOR, css).click()
    _wait(lambda: _page(driver, "window.annotatePage.answers") > before, 20, f"the answer to {css}")
    answer: dict[str, Any] = _page(driver, "window.annotatePage.lastAnswer")
    assert answer["ok"], answer
    return answer


def _colours_in(png: bytes, box: dict[str, float]) -> int:
    """Distinct colours (5 bits a channel) of the screenshot inside ``box`` (CSS pixels)."""
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    x, y = int(box["x"]), int(box["y"])
    region = image[y:y + int(box["height"]), x:x + int(box["width"])] >> 3
    return len(np.unique(region.reshape(-1, 3), axis=0))


@needs_browser
def test_page_edits_in_a_browser(leaf_bag: BagTruth, tmp_path: Path,
                                 start_annotate: Callable[..., Annotate], browser: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import Select

    labels = tmp_path / "labels"
    run = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels),
                         "--user", "ana")
    label_file = labels / "synthetic_leaf1.contact.json"

    # Opened as soon as it is served, while the bag is read (the page says so, then shows it).
    browser.get(run.url)
    _wait(lambda: _page(browser, "window.annotatePage.state?.phase === 'ready'"), 90, "the page")
    # The viewer has the recording and reports its time cursor.
    _wait(lambda: _page(browser, "window.annotatePage.events.some(e => e.type === 'recording_open')"),
          60, "the web viewer to open the recording")
    # The edits wait until the viewer holds the bag (it answered the seek to the first frame).
    _wait(lambda: _page(browser, "window.annotatePage.editable"), 300, "the edits enabled",
          lambda: _events(browser))

    # 1. Drag the alpha_offset slider's thumb to the right (real mouse events).
    slider = browser.find_element(By.ID, "range-alpha_offset")
    before = float(slider.get_attribute("value"))
    lo, hi = float(slider.get_attribute("min")), float(slider.get_attribute("max"))
    width = slider.size["width"]
    thumb_dx = (before - lo) / (hi - lo) * width - width / 2  # from the slider's centre
    answers = _page(browser, "window.annotatePage.answers")
    (ActionChains(browser).move_to_element_with_offset(slider, int(thumb_dx), 0)
     .click_and_hold().move_by_offset(12, 0).move_by_offset(12, 0).release().perform())
    _wait(lambda: _page(browser, "window.annotatePage.answers") > answers, 20, "the slider's change")
    dragged = float(slider.get_attribute("value"))
    assert dragged > before
    assert _page(browser, "window.annotatePage.lastAnswer.ok")
    assert _page(browser, "window.annotatePage.state.generation") == 1

    # 2. Move the time cursor with the page's own control; the viewer reports it there.
    cursor = browser.find_element(By.ID, "cursor")
    cursor.click()
    cursor.send_keys(Keys.CONTROL, "a")
    cursor.send_keys("4", Keys.ENTER)
    _wait(lambda: _page(browser, "window.annotatePage.events.some(e => e.type === 'time_update'"
                                 " && Math.abs(window.annotatePage.cursor_s - 4) < 1e-6)"),
          20, "the viewer's time cursor at 4 s", lambda: _events(browser))
    card = browser.find_element(By.ID, "current").text
    assert "leaf" in card and "auto" in card
    # On the clock the layouts show (seconds from the bag's start), not the wall clock: a
    # seek on bag_time would switch the viewer's axes to dates.
    sent = _page(browser, "window.annotatePage.lastTimeCtrl")
    assert sent["timeline"] == paths.SECONDS_TIMELINE and sent["duration_nanos"] == "4000000000"

    # 3. Split at the cursor, relabel the part at the cursor as twig, undo the relabel, save.
    _click(browser, "button[data-edit=split]")
    Select(browser.find_element(By.ID, "relabel-class")).select_by_value("twig")
    relabelled = _click(browser, "button[data-edit=relabel]")
    assert "relabel" in relabelled["message"]
    assert "twig" in browser.find_element(By.ID, "current").text
    # Undo with tune's key (u), on the page, not in a field.
    answers = _page(browser, "window.annotatePage.answers")
    browser.find_element(By.ID, "bag-name").click()
    ActionChains(browser).send_keys("u").perform()
    _wait(lambda: _page(browser, "window.annotatePage.answers") > answers, 20, "the undo key")
    assert _page(browser, "window.annotatePage.lastAnswer.message").startswith("undid")
    assert "leaf" in browser.find_element(By.ID, "current").text
    _click(browser, "#save")
    assert browser.find_element(By.ID, "label-state").get_attribute("data-saved") == "true"

    # The label file: the planted contacts, the first split at the cursor into two manual
    # leaf halves (the relabel undone), the dragged alpha, history params + split only.
    doc = json.loads(label_file.read_text(encoding="utf-8"))
    assert doc["params"]["alpha_offset"] == pytest.approx(dragged)
    contacts = [s for s in doc["segments"] if s["contact"]]
    (c0s, c0e), (c1s, c1e) = leaf_bag.contacts_s
    assert [s["label"] for s in contacts] == ["leaf", "leaf", "leaf"]
    first, second, third = contacts
    assert first["start_s"] == pytest.approx(c0s, abs=0.05)
    assert first["end_s"] == second["start_s"] == pytest.approx(4.0, abs=1e-6)
    assert second["end_s"] == pytest.approx(c0e, abs=0.05)
    assert first["source"] == second["source"] == "manual"
    assert (third["start_s"], third["end_s"]) == (pytest.approx(c1s, abs=0.05),
                                                 pytest.approx(c1e, abs=0.05))
    assert third["source"] == "auto"
    assert [h["op"] for h in doc["history"]] == ["replace_auto", "split"]
    assert doc["history"][-1]["user"] == "ana"

    # The viewer rendered: its canvas region of a screenshot holds many colours (the mel
    # spectrogram, the camera frame, the lanes), not a blank or one-colour loader.
    time.sleep(1.0)
    box = browser.find_element(By.ID, "viewer").rect
    png = screenshot_png(browser)
    (tmp_path / "annotate.png").write_bytes(png)
    assert _colours_in(png, box) > 300, "the viewer's canvas looks blank"
    assert run.stop() == 143

"""The annotate page's aligned editing strip in a real browser (``page_driver``: headless
chromium), on a real server and a real planted bag, as a user drives it:

* the page opens loading (edits disabled), then on the first camera frame;
* one instant is one column: the cursor (drawn in the strip's cursor colour) is found in
  every row of a screenshot at two window sizes and three times, at the column the time maps
  to, within 1 px; at a planted boundary the labels lane changes colour at that column;
* a planted boundary's edge dragged by a known amount with the mouse (zoomed in with the
  keys): the label file holds the moved, manual interval within one envelope frame of the
  target and the edit in its history; Esc during a drag changes nothing; undo restores it;
* a click selects an interval, and "end here" moves the selection's end to the cursor.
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
from page_driver import (
    needs_browser,
    page,
    screenshot_png,
    start_chromium,
    strip_column,
    strip_cursor_columns,
    wait,
)
from PIL import Image

from contact_viewer.synthetic import BagTruth

#: Window sizes the alignment is measured at.
SIZES = ((1280, 800), (1920, 1080))
#: Cursor times, seconds from the bag's start.
TIMES = (3.0, 7.5, 12.25)


@pytest.fixture
def browser() -> Iterator[Any]:
    driver = start_chromium(*SIZES[0])
    try:
        yield driver
    finally:
        driver.quit()


def _screenshot(driver: Any) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(screenshot_png(driver))).convert("RGB"))


def _seek(driver: Any, t: float) -> None:
    driver.execute_script(f"window.annotatePage.seekTo({t})")
    wait(lambda: page(driver, f"Math.abs(window.annotatePage.strip.cursor_s - {t}) < 1e-9"),
         10, f"the strip's cursor at {t} s")
    driver.execute_script("return new Promise(r => requestAnimationFrame(() => "
                          "requestAnimationFrame(r)))")


def _shot_at(driver: Any, t: float) -> tuple[dict[str, Any], np.ndarray]:
    """The strip's geometry and a screenshot with its cursor at ``t`` seconds before and after
    the shot: the viewer may still echo an earlier seek's (or click's) time and move the
    cursor back after this one, so the seek is made again until it holds (5 tries)."""
    for _ in range(5):
        _seek(driver, t)
        g = _geometry(driver)
        shot = _screenshot(driver)
        if page(driver, f"Math.abs(window.annotatePage.strip.cursor_s - {t}) < 1e-9"):
            break
    return g, shot


def _geometry(driver: Any) -> dict[str, Any]:
    geometry: dict[str, Any] = page(driver, "window.annotatePage.strip.geometry()")
    return geometry


def _answers(driver: Any) -> int:
    n: int = page(driver, "window.annotatePage.answers")
    return n


def _at(driver: Any, t: float, row: str) -> tuple[int, int]:
    """Selenium's offset (from the canvas's centre, whole CSS pixels) of time ``t`` in the
    middle of the strip's ``row``: from the strip's own mapping (canvas coordinates)."""
    x, y, w, h = page(driver, f"(() => {{ const s = window.annotatePage.strip; "
                              f"const r = s.row({json.dumps(row)}); "
                              f"return [s.xOf({t}), r.top + r.h / 2, s.width, s.height]; }})()")
    return round(x - w / 2), round(y - h / 2)


def _drag(driver: Any, t_from: float, t_to: float, *, release: bool = True,
          before_release: Callable[[], None] | None = None) -> None:
    """Press on the labels lane at ``t_from``, move to ``t_to`` in two steps, release."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = driver.find_element(By.ID, "strip-canvas")
    (x0, y), (x1, _) = _at(driver, t_from, "labels"), _at(driver, t_to, "labels")
    half = (x1 - x0) // 2
    (ActionChains(driver).move_to_element_with_offset(canvas, x0, y).click_and_hold()
     .move_by_offset(half, 0).move_by_offset(x1 - x0 - half, 0).perform())
    if before_release is not None:
        before_release()
    if release:
        ActionChains(driver).release().perform()


@needs_browser
def test_strip_aligns_and_edits(leaf_bag: BagTruth, tmp_path: Path,
                                start_annotate: Callable[..., Annotate], browser: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    labels = tmp_path / "labels"
    run = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels), "--user", "ana")
    label_file = labels / "synthetic_leaf1.contact.json"
    browser.get(run.url)

    # Loading: the page says so and the edits wait, until the viewer holds the bag.
    seen: list[bool] = []

    def editable() -> bool:
        state = page(browser, "{editable: window.annotatePage.editable, "
                              "banner: document.getElementById('banner').textContent, "
                              "split: document.querySelector('[data-edit=split]').disabled}")
        if state and not state["editable"]:
            seen.append(state["split"] and state["banner"].startswith("loading"))
        return bool(state and state["editable"])

    wait(editable, 300, "the edits enabled")
    seen_waiting = any(seen)
    assert seen_waiting, "the page never said it was loading with the edits disabled"
    wait(lambda: page(browser, "window.annotatePage.strip && window.annotatePage.strip.data"),
         30, "the strip's data")
    # Opened on the first camera frame (the viewer answered there).
    st = page(browser, "window.annotatePage.state")
    assert st["open_s"] > 0
    assert page(browser, "window.annotatePage.cursor_s") == pytest.approx(st["open_s"], abs=1e-9)

    # Row names and legends sit in the gutter (never over the data), full text on hover.
    g = _geometry(browser)
    labels_box = page(browser, "[...document.querySelectorAll('.strip-label span')].map(s => "
                               "[s.textContent, s.title, s.getBoundingClientRect().right])")
    assert labels_box and all(text.lstrip("\u2504 ").split(" ")[0] in title
                              for text, title, _ in labels_box)
    assert max(right for *_, right in labels_box) <= g["left"] + g["gutter"]

    # One instant, one column: every row, two window sizes, three times.
    for width, height in SIZES:
        browser.set_window_size(width, height)
        wait(lambda w=width: page(browser, f"window.annotatePage.strip.width > {w} - 700"), 10,
             "the strip laid out")
        for t in TIMES:
            g, shot = _shot_at(browser, t)
            columns = strip_cursor_columns(shot, g)
            expected = strip_column(g, t)
            assert set(columns) >= {"axis", "envelope", "labels", "force", "mel"}
            off = {k: c - expected for k, c in columns.items() if abs(c - expected) > 1.0}
            assert not off, f"{width}x{height}, {t} s: rows off their column: {off}"
            assert max(columns.values()) - min(columns.values()) <= 1, columns

    # A click on the strip's background moves the viewer's time cursor (time_ctrl sent).
    canvas = browser.find_element(By.ID, "strip-canvas")
    g = _geometry(browser)
    ActionChains(browser).move_to_element_with_offset(canvas, *_at(browser, 6.0, "envelope")
                                                      ).click().perform()
    px_s = (g["t1"] - g["t0"]) / g["plotW"]
    sent = wait(lambda: page(browser, "window.annotatePage.lastTimeCtrl"), 10, "a time_ctrl")
    wait(lambda: abs(int(page(browser, "window.annotatePage.lastTimeCtrl.duration_nanos"))
                     / 1e9 - 6.0) <= px_s, 10, "the viewer sent to 6 s", lambda: str(sent))
    assert abs(page(browser, "window.annotatePage.strip.cursor_s") - 6.0) <= px_s

    # At a planted boundary the lane's colour changes at the cursor's column.
    intervals = page(browser, "window.annotatePage.state.intervals")
    contact_i = next(i for i, s in enumerate(intervals) if s["contact"])
    edge = intervals[contact_i]["start_s"]
    g, image = _shot_at(browser, edge)  # the click's time_ctrl may still come back
    column = strip_cursor_columns(image, g)["labels"]
    lane = next(r for r in g["rows"] if r["key"] == "labels")
    y = int(lane["top"] + lane["h"] * 0.75)
    greenish = [int(px[1]) - max(int(px[0]), int(px[2])) > 40
                for px in (image[y, column - 2], image[y, column + 2])]
    assert greenish == [False, True], (image[y, column - 3:column + 4].tolist())

    # Zoom in with the keys (about the cursor), then drag the contact's start 0.1 s earlier.
    browser.find_element(By.ID, "bag-name").click()
    for _ in range(3):
        ActionChains(browser).send_keys("+").perform()
    wait(lambda: page(browser, "window.annotatePage.strip.t1 - window.annotatePage.strip.t0 < 2"),
         5, "the strip zoomed in")
    frame = page(browser, "window.annotatePage.strip.data.frame")
    target = edge - 0.1
    before = _answers(browser)
    readout: list[str] = []
    _drag(browser, edge, target, before_release=lambda: readout.append(
        page(browser, "document.querySelector('.strip-readout').textContent")))
    wait(lambda: _answers(browser) > before, 30, "the move's answer")
    answer = page(browser, "window.annotatePage.lastAnswer")
    assert answer["ok"], answer
    assert answer["message"].startswith("move edge")
    new_start = answer["state"]["intervals"][contact_i]["start_s"]
    assert readout and readout[0].split(" s")[0] == f"{new_start:.3f}"  # shown while dragged
    doc = json.loads(label_file.read_text(encoding="utf-8"))
    moved = doc["segments"][contact_i]
    assert moved["source"] == "manual" and moved["contact"]
    assert abs(moved["start_s"] - target) <= frame["hop_s"]
    assert doc["segments"][contact_i - 1]["end_s"] == moved["start_s"]
    assert doc["history"][-1]["op"] == "move_edge"
    assert doc["history"][-1]["args"]["t"] == pytest.approx(edge, abs=1e-6)
    # The interval list shows it.
    # Read in the page in one script: the list may be drawn again between two WebDriver calls
    # (a state refresh), which left a found row stale once under a full-suite run.
    cell = (f"(document.querySelectorAll('#intervals tbody tr')[{contact_i}] || "
            "{querySelectorAll: () => []}).querySelectorAll('td')[2]?.textContent?.trim()")
    shown = f"{moved['start_s']:.3f}"
    wait(lambda: page(browser, cell) == shown, 10.0, f"the interval list showing {shown}",
         lambda: repr(page(browser, cell)))

    # Esc during a drag: nothing sent, the file unchanged.
    saved = label_file.read_bytes()
    before = _answers(browser)
    _drag(browser, moved["start_s"], moved["start_s"] + 0.05, release=False)
    ActionChains(browser).send_keys(Keys.ESCAPE).perform()
    ActionChains(browser).release().perform()
    time.sleep(1.5)
    assert _answers(browser) == before
    assert page(browser, "window.annotatePage.strip.drag") is None
    assert label_file.read_bytes() == saved

    # Undo (tune's key u) restores the planted boundary.
    ActionChains(browser).send_keys("u").perform()
    wait(lambda: _answers(browser) > before, 30, "the undo")
    doc = json.loads(label_file.read_text(encoding="utf-8"))
    restored = doc["segments"][contact_i]
    assert restored["start_s"] == pytest.approx(edge, abs=1e-6)
    assert restored["source"] == "auto"
    assert "move_edge" not in [h["op"] for h in doc["history"]]

    # Select the second contact with a click; "end here" moves its end to the cursor.
    ActionChains(browser).send_keys("0").perform()
    second = max(i for i, s in enumerate(intervals) if s["contact"])
    s2 = intervals[second]
    inside = round(s2["end_s"] - 0.5, 3)
    _seek(browser, inside)
    ActionChains(browser).move_to_element_with_offset(
        canvas, *_at(browser, (s2["start_s"] + inside) / 2, "labels")).click().perform()
    wait(lambda: page(browser, f"window.annotatePage.strip.selected === {second}"), 5,
         "the interval selected")
    assert f"#{second + 1}" in browser.find_element(By.ID, "edit-target").text
    before = _answers(browser)
    browser.find_element(By.CSS_SELECTOR, "button[data-edit=end]").click()
    wait(lambda: _answers(browser) > before, 30, "end here")
    doc = json.loads(label_file.read_text(encoding="utf-8"))
    assert doc["segments"][second]["end_s"] == pytest.approx(inside, abs=1e-6)
    assert doc["segments"][second]["source"] == "manual"
    assert run.stop() == 143

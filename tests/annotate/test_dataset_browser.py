"""The dataset page driven in a real browser (Debian's chromium), as a user would, on a
folder of 20 short bags of two embodiments (16 segmented first) and a real evaluation of
four of them: the table sorted and filtered, the third bag opened, edited, the next bag by
its key (n), a threshold changed there and carried to its embodiment through the preview,
the label files read back; then an error of the evaluation clicked: the viewer's time sent
to that window, in the bag it belongs to.

With ``CONTACT_VIEWER_SHOTS=DIR`` docs/editing.md's pictures are saved there (dataset.png,
dataset_error.png). Without chromium the test skips (unless CONTACT_VIEWER_REQUIRE_VIEWER=1).
"""

from __future__ import annotations

import io
import json
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from annotate_harness import Annotate
from constant_model import constant_features_model
from dataset_bags import write_dataset
from page_driver import needs_browser, screenshot_png, start_chromium, strip_column, strip_cursor_columns
from page_driver import wait as _wait
from PIL import Image

from blueprints import paths
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.settings import BagSettings
from contact_viewer.session.edit_lock import lock_holder

N_BAGS = 20


@pytest.fixture
def browser() -> Iterator[Any]:
    driver = start_chromium(1600, 900)
    try:
        yield driver
    finally:
        driver.quit()


def _js(driver: Any, expr: str) -> Any:
    return driver.execute_script(f"return ({expr})")


def _shot(driver: Any, tmp_path: Path, name: str) -> None:
    out = Path(os.environ.get("CONTACT_VIEWER_SHOTS") or tmp_path)
    out.mkdir(parents=True, exist_ok=True)
    image = Image.open(io.BytesIO(screenshot_png(driver))).convert("RGB")
    image.quantize(colors=255).save(out / name, optimize=True)


def _label(path: Path) -> dict[str, Any]:
    return dict(json.loads(path.read_text(encoding="utf-8")))


def _leave(driver: Any) -> None:
    """Mark the page being left (the editing page shows the next bag's state while the
    browser waits for it to be read, before it goes there)."""
    driver.execute_script("window.leaving = true")


def _bag_page(driver: Any, name: str) -> None:
    """Wait until a new editing page shows ``name`` read, its viewer with the recording."""
    _wait(lambda: _js(driver, "!window.leaving && "
                              f"window.annotatePage?.state?.bag_name === {json.dumps(name)} && "
                              "window.annotatePage.state.phase === 'ready' && "
                              "window.bagBar?.ready"), 90, f"{name}'s editing page")
    _wait(lambda: _js(driver, "window.annotatePage.events.some(e => e.type === 'recording_open')"),
          60, "the web viewer to open the recording")
    # The edits wait until the viewer holds the bag (it answered the seek to the first frame).
    _wait(lambda: _js(driver, "window.annotatePage.editable"), 300, "the edits enabled")


@needs_browser
def test_dataset_page_in_a_browser(tmp_path: Path, start_annotate: Callable[..., Annotate],
                                   browser: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    folder = tmp_path / "bags"
    bags = write_dataset(folder, N_BAGS)
    labels = tmp_path / "labels"
    session = BagSettings(labels_dir=labels)
    segmented = sorted(bags)[:16]  # the first 16 by name; 4 robot bags have no label file
    segment_bags(segmented, SegmentSettings(session=session))
    model = constant_features_model(tmp_path / "always_ambient", "ambient")
    evaluated = [b for b in sorted(bags) if "robot" in b.name][:4]
    evaluate(evaluated, EvaluateSettings(model=model, session=session, out=tmp_path / "ev",
                                         viewer=False, cache=False))

    run = start_annotate(str(folder), "--labels-dir", str(labels), "--user", "ana",
                         "--evaluation", str(tmp_path / "ev"))
    browser.get(run.url)
    _wait(lambda: _js(browser, "window.datasetPage?.ready"), 60, "the dataset page")
    rows = browser.find_elements(By.CSS_SELECTOR, "#bags tbody tr")
    assert len(rows) == N_BAGS
    assert "review first" in browser.find_element(By.ID, "rule").text

    # Sort by duration (a click on its head), then descending (a second click).
    def column(key: str) -> list[str]:
        index = _js(browser, f"[...document.querySelectorAll('#heads th')].findIndex("
                             f"th => th.dataset.key === '{key}')")
        return [r.find_elements(By.TAG_NAME, "td")[index].text
                for r in browser.find_elements(By.CSS_SELECTOR, "#bags tbody tr")]

    browser.find_element(By.CSS_SELECTOR, "#heads th[data-key=duration_s]").click()
    durations = [float(x) for x in column("duration_s")]
    assert durations == sorted(durations) and durations[0] < durations[-1]
    browser.find_element(By.CSS_SELECTOR, "#heads th[data-key=duration_s]").click()
    assert [float(x) for x in column("duration_s")] == sorted(durations, reverse=True)
    # Filter: the robot bags, then the label files not yet written.
    browser.find_element(By.CSS_SELECTOR, "input[data-filter=embodiment]").send_keys("robot")
    assert set(column("embodiment")) == {"robot"} and len(column("embodiment")) == N_BAGS // 2
    from selenium.webdriver.support.ui import Select

    Select(browser.find_element(By.CSS_SELECTOR, "select[data-filter=state]")).select_by_value(
        "none")
    assert len(column("name")) == 4 and set(column("state")) == {"none"}
    browser.find_element(By.ID, "clear-filters").click()
    assert len(column("name")) == N_BAGS
    # Errors per trial: the evaluated bags only.
    errors = dict(zip(column("name"), column("errors"), strict=True))
    assert all(errors[b.name].split("/")[0] != "0" for b in evaluated)
    assert all(errors[b.name] == "" for b in bags if b not in evaluated)

    # By name; open the third bag.
    browser.find_element(By.CSS_SELECTOR, "#heads th[data-key=name]").click()
    names = column("name")
    assert names == sorted(names)
    third, fourth = names[2], names[3]
    _leave(browser)
    browser.find_elements(By.CSS_SELECTOR, "#bags tbody tr")[2].click()
    _bag_page(browser, third)
    third_label = labels / third.replace(".bag", ".contact.json")
    assert lock_holder(third_label) is not None

    # Edit it: split at 2 s (the page's own cursor control and button).
    cursor = browser.find_element(By.ID, "cursor")
    cursor.click()
    cursor.send_keys(Keys.CONTROL, "a")
    cursor.send_keys("2", Keys.ENTER)
    _wait(lambda: _js(browser, "Math.abs(window.annotatePage.cursor_s - 2) < 1e-6"), 20,
          "the cursor at 2 s")
    answers = _js(browser, "window.annotatePage.answers")
    browser.find_element(By.CSS_SELECTOR, "button[data-edit=split]").click()
    _wait(lambda: _js(browser, f"window.annotatePage.answers > {answers}"), 20, "the split")
    assert _js(browser, "window.annotatePage.lastAnswer.ok"), _js(browser,
                                                                  "window.annotatePage.lastAnswer")
    doc = _label(third_label)
    assert [h["op"] for h in doc["history"]][-1] == "split"
    split_manual = [s for s in doc["segments"] if s["source"] == "manual"]
    assert split_manual and any(s["end_s"] == pytest.approx(2.0) for s in split_manual)

    # The next bag by its key: the third's lock released, the fourth's taken.
    browser.find_element(By.ID, "bag-name").click()
    _leave(browser)
    ActionChains(browser).send_keys("n").perform()
    _bag_page(browser, fourth)
    fourth_label = labels / fourth.replace(".bag", ".contact.json")
    assert lock_holder(third_label) is None and lock_holder(fourth_label) is not None

    # A threshold changed on it (tune's key A: alpha_offset one step up), then carried to
    # the other bags of its embodiment: the preview first, then the write.
    answers = _js(browser, "window.annotatePage.answers")
    browser.find_element(By.ID, "bag-name").click()
    ActionChains(browser).send_keys("A").perform()
    _wait(lambda: _js(browser, f"window.annotatePage.answers > {answers}"), 30, "alpha up")
    alpha = _label(fourth_label)["params"]["alpha_offset"]
    embodiment = "probe" if "probe" in fourth else "robot"
    browser.find_element(By.ID, "bar-embodiment").click()
    _wait(lambda: _js(browser, "window.bagBar.job?.kind === 'preview' && "
                               "window.bagBar.job.finished"), 240, "the preview")
    job = _js(browser, "window.bagBar.job")
    assert job["error"] is None, job
    summary = browser.find_element(By.CSS_SELECTOR, "#bar-job .summary").text
    assert summary == job["summary"] and "bag" in summary
    targets = {c["bag"] for c in job["changes"]}
    assert targets == {b.name for b in bags if embodiment in b.name} - {fourth}
    before = {b.name: (labels / b.name.replace(".bag", ".contact.json")) for b in bags}
    assert _label(third_label)["params"]["alpha_offset"] != alpha  # nothing written yet
    browser.find_element(By.ID, "bar-write").click()
    _wait(lambda: _js(browser, "window.bagBar.job?.kind === 'apply' && "
                               "window.bagBar.job.finished"), 120, "the write")
    assert _js(browser, "window.bagBar.job.error") is None
    for name in targets:
        doc = _label(before[name])
        assert doc["params"]["alpha_offset"] == pytest.approx(alpha), name
        assert doc["history"][-1]["op"] == "apply_params", name
    # The third bag's split is kept (manual intervals are never replaced).
    kept = [s for s in _label(third_label)["segments"] if s["source"] == "manual"]
    assert kept == split_manual

    # Back to the table (Esc): the third bag's row says edited.
    browser.find_element(By.ID, "bag-name").click()
    _leave(browser)
    ActionChains(browser).send_keys(Keys.ESCAPE).perform()
    _wait(lambda: _js(browser, "!window.leaving && window.datasetPage?.ready"), 60,
          "the dataset page again")
    states = dict(zip(column("name"), column("state"), strict=True))
    assert states[third] == "edited"
    time.sleep(0.5)
    _shot(browser, tmp_path, "dataset.png")

    # The errors table: most confident first, filterable by kind; a click opens that bag
    # with the viewer's time at that window.
    shown = _js(browser, "[...document.querySelectorAll('#errors tbody tr')].map("
                         "tr => [tr.dataset.bag, Number(tr.dataset.start)])")
    assert shown and {bag for bag, _ in shown} <= {b.name for b in evaluated}
    confidences = [float(c.text) for c in browser.find_elements(
        By.CSS_SELECTOR, "#errors tbody tr td:last-child")]
    assert confidences == sorted(confidences, reverse=True)
    pick = len(shown) // 2
    bag, start_s = shown[pick]
    _leave(browser)
    browser.find_elements(By.CSS_SELECTOR, "#errors tbody tr")[pick].click()
    _bag_page(browser, bag)
    want = str(round(start_s * 1e9))
    _wait(lambda: _js(browser, f"window.annotatePage.lastTimeCtrl?.duration_nanos === '{want}'"),
          30, f"the time control at {start_s} s")
    sent = _js(browser, "window.annotatePage.lastTimeCtrl")
    assert sent["timeline"] == paths.SECONDS_TIMELINE and sent["duration_nanos"] == want
    # The viewer reports its cursor there: it holds the bag's timeline (an empty recording,
    # as a viewer connected before the bag was logged showed, has none to put it on).
    _wait(lambda: _js(browser, f"Math.abs(window.annotatePage.viewer_s - {start_s}) < 1e-6"), 60,
          "the viewer's cursor at the window", lambda: json.dumps(_js(
              browser, "{viewer_s: window.annotatePage.viewer_s, openAt: window.bagBar.openAt, "
                       "events: window.annotatePage.events.slice(-6)}")))
    # The evaluation's prediction and error lanes: rows of the page's strip too.
    rows = "window.annotatePage.strip?.geometry().rows.map(r => r.key) || []"
    _wait(lambda: {"prediction", "errors"} <= set(_js(browser, rows)), 30,
          "the strip's model rows", lambda: json.dumps(_js(browser, rows)))
    time.sleep(1.0)
    # One instant, one column: the strip's cursor (at the window) in the model rows too.
    shot = np.asarray(Image.open(io.BytesIO(screenshot_png(browser))).convert("RGB"))
    geometry = _js(browser, "window.annotatePage.strip.geometry()")
    at = strip_column(geometry, _js(browser, "window.annotatePage.strip.cursor_s"))
    columns = strip_cursor_columns(shot, geometry)
    for key in ("labels", "prediction", "errors", "envelope"):
        assert abs(columns[key] - at) <= 1.0, (key, columns, at)
    _shot(browser, tmp_path, "dataset_error.png")
    assert run.stop() == 143

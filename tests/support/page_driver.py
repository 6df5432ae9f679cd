"""Headless chromium driving the annotate page (Debian's chromium and chromedriver, through
Selenium; Selenium Manager never runs, nothing is downloaded): the browser, waiting on the
page's state, and reading it (``window.annotatePage``).

Chromium renders the Rerun web viewer with SwiftShader's WebGL (``--use-angle=swiftshader``;
headless chromium offers the viewer no WebGPU adapter, so it takes WebGL by itself). Without
chromium the browser tests skip, unless ``CONTACT_VIEWER_REQUIRE_VIEWER=1`` (as in CI, which
installs it): then they fail.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
MISSING = None if CHROMIUM and CHROMEDRIVER else "chromium and chromedriver are not installed"
needs_browser = pytest.mark.skipif(
    MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"no browser to drive the page: {MISSING} (Debian: chromium chromium-driver)")

#: Chromium's options: headless, software WebGL (SwiftShader), no extras.
CHROME_ARGS = ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
               "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--no-first-run", "--disable-extensions", "--force-device-scale-factor=1")


def start_chromium(width: int = 1600, height: int = 1000) -> Any:
    """A headless chromium of ``width`` x ``height`` (the window; quit it when done)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    assert CHROMIUM and CHROMEDRIVER, MISSING
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in (*CHROME_ARGS, f"--window-size={width},{height}"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(30)
    return driver


def wait(predicate: Callable[[], Any], timeout_s: float, what: str,
         detail: Callable[[], str] | None = None) -> Any:
    """``predicate()``'s first truthy value within ``timeout_s`` seconds, else an
    AssertionError naming ``what`` (and ``detail()``). A script that timed out (the page's
    thread held by the viewer, on a busy machine) counts as not yet."""
    from selenium.common.exceptions import TimeoutException

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            value = predicate()
        except TimeoutException:
            value = None
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}"
                         + (f": {detail()}" if detail else ""))


def page(driver: Any, expr: str) -> Any:
    """``expr`` evaluated in the page (``window.annotatePage`` holds its state)."""
    return driver.execute_script(f"return window.annotatePage && ({expr})")


def screenshot_png(driver: Any, tries: int = 6) -> bytes:
    """The page's screenshot (PNG); tried again when the renderer does not answer in time
    (chromedriver gives it 10 s; the software-rendered viewer can hold it longer)."""
    from selenium.common.exceptions import TimeoutException

    for attempt in range(tries):
        try:
            png: bytes = driver.get_screenshot_as_png()
            return png
        except TimeoutException:
            if attempt == tries - 1:
                raise
            time.sleep(2.0)
    raise AssertionError("unreachable")


#: The annotate strip's cursor colour (strip.js CURSOR_COLOR), RGB.
STRIP_CURSOR = (0, 255, 255)


def strip_cursor_columns(image: Any, geometry: dict[str, Any]) -> dict[str, int]:
    """The cursor's column in each row of the annotate strip (page pixels), from a screenshot
    (an (H, W, 3) uint8 array) and the strip's ``geometry()``."""
    import numpy as np

    left = int(geometry["left"] + geometry["gutter"])
    right = int(geometry["left"] + geometry["gutter"] + geometry["plotW"])
    out: dict[str, int] = {}
    for row in geometry["rows"]:
        top, h = round(row["top"]), int(row["h"])
        band = image[top + 1:top + h - 1, left:right]
        hits = np.all(band == STRIP_CURSOR, axis=2).sum(axis=0)
        columns = np.flatnonzero(hits >= 0.8 * band.shape[0])
        assert columns.size, f"no cursor column in the {row['key']} row"
        assert columns.max() - columns.min() <= 1, (row["key"], columns + left)
        out[row["key"]] = int(columns[0]) + left
    return out


def strip_column(geometry: dict[str, Any], t: float) -> float:
    """The page x (CSS pixels) where the strip maps ``t`` seconds, from its ``geometry()``."""
    span = geometry["t1"] - geometry["t0"]
    x: float = geometry["left"] + geometry["gutter"] + (t - geometry["t0"]) / span * geometry["plotW"]
    return x

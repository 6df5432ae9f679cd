"""Latency of ``contact-viewer annotate``: a slider change in the page -> the new intervals and
thresholds logged into the recording the page's viewer shows.

Runs ``contact-viewer annotate BAG --no-browser`` on a synthetic 15 s leaf bag
(the tests' bag) and drives its page in headless chromium (Debian's ``chromium`` and
``chromium-driver``, SwiftShader WebGL), as a browser does when a slider is released: the
slider's value set and its ``change`` event dispatched. For each change it reports

* **server**: the session's ``shown_ms`` (``session.tuning.TuneChange``): from the request
  to the re-segmentation done, the new generation's threshold lines and interval lane logged,
  the layout sent and the recording flushed to its gRPC server (what the viewer streams);
* **save**: the atomic save of the label file that follows;
* **page**: from the ``change`` event to the page holding the server's answer (HTTP, server,
  save and JSON), measured in the page with ``performance.now()``;
* **network**: the same request from sent to answered as the browser's network stack timed
  it (``PerformanceResourceTiming``): unlike **page**, not delayed while the viewer holds the
  page's main thread.

* **drag**: an interval's edge dragged in the page's editing strip with the mouse (real
  mouse events through chromedriver, zoomed in to ~1.9 s with the ``+`` key), from the
  mouse's release to the lane redrawn in the strip with the server's answer (the move
  logged into the recording, flushed to its gRPC server and saved: the server's part is
  reported as **drag server**, the request as the browser's network timed it as **drag
  network**); the viewer's own repaint that follows is not observable from the page.

    .venv/bin/python benchmarks/bench_annotate.py [--changes 30] [--drags 30]
        [--screenshot docs/images/annotate.png]

``--screenshot`` then splits the second contact at its middle, relabels its second half as
twig, puts the cursor in it and saves a picture of the whole page (a PNG of at most 256
colours). Timings on a shared 2-core machine are noisy: look at the spread.
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from annotate_harness import Annotate
from child_env import headless_env
from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By

from contact_viewer.synthetic import BagSpec, write_bag

CHROME_ARGS = ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
               "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=1600,1000")


def _wait(driver: Any, expr: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if driver.execute_script(f"return !!(window.annotatePage && ({expr}))"):
            return
        time.sleep(0.05)
    raise SystemExit(f"timed out waiting for {expr}")


def _set_slider(driver: Any, name: str, value: float) -> dict[str, Any]:
    """Set a slider as a released drag does; the server's answer."""
    before = driver.execute_script("return window.annotatePage.answers")
    driver.execute_script(
        "const r = document.getElementById(arguments[0]); r.value = arguments[1];"
        "r.dispatchEvent(new Event('input', {bubbles: true}));"
        "r.dispatchEvent(new Event('change', {bubbles: true}));", f"range-{name}", str(value))
    _wait(driver, f"window.annotatePage.answers > {before}", 30)
    answer: dict[str, Any] = driver.execute_script("return window.annotatePage.lastAnswer")
    if not answer["ok"]:
        raise SystemExit(f"refused: {answer['message']}")
    return answer


def _click(driver: Any, css: str) -> None:
    before = driver.execute_script("return window.annotatePage.answers")
    driver.execute_script(f"document.querySelector({json.dumps(css)}).click()")
    _wait(driver, f"window.annotatePage.answers > {before}", 30)


def _drag_edge(driver: Any, t_from: float, t_to: float) -> dict[str, Any]:
    """Drag the strip's edge at ``t_from`` to ``t_to`` with the mouse; the server's answer."""
    canvas = driver.find_element(By.ID, "strip-canvas")
    # Canvas coordinates from the strip's own mapping; Selenium offsets from the centre.
    x0, x1, y, w, h = driver.execute_script(
        "const s = window.annotatePage.strip, r = s.row('labels');"
        "return [s.xOf(arguments[0]), s.xOf(arguments[1]), r.top + r.h / 2, s.width, s.height]",
        t_from, t_to)
    before = driver.execute_script("return window.annotatePage.answers")
    (ActionChains(driver).move_to_element_with_offset(canvas, round(x0 - w / 2), round(y - h / 2))
     .click_and_hold().move_by_offset(round(x1 - x0), 0).release().perform())
    _wait(driver, f"window.annotatePage.answers > {before}", 30)
    answer: dict[str, Any] = driver.execute_script("return window.annotatePage.lastAnswer")
    if not answer["ok"]:
        raise SystemExit(f"refused: {answer['message']}")
    return answer


def _drags(driver: Any, n: int) -> tuple[list[float], list[float], list[float]]:
    """``n`` drags of the first contact's start, 50 ms back and forth; (page ms, server ms,
    network ms: the request as the browser's network stack timed it)."""
    intervals = driver.execute_script("return window.annotatePage.state.intervals")
    i = next(k for k, s in enumerate(intervals) if s["contact"])
    driver.execute_script(f"window.annotatePage.seekTo({intervals[i]['start_s']})")
    driver.find_element(By.ID, "bag-name").click()
    for _ in range(3):
        ActionChains(driver).send_keys("+").perform()
    time.sleep(0.5)
    server = []
    done = len(driver.execute_script("return window.annotatePage.dropLatencies"))
    sent = len(driver.execute_script("return window.annotatePage.networkLatencies"))
    for k in range(n):
        edge = driver.execute_script("return window.annotatePage.state.intervals")[i]["start_s"]
        answer = _drag_edge(driver, edge, edge + (-0.05 if k % 2 == 0 else 0.05))
        server.append(answer["shown_ms"])
    page: list[float] = driver.execute_script("return window.annotatePage.dropLatencies")[done:]
    network: list[float] = driver.execute_script(
        "return window.annotatePage.networkLatencies")[sent:]
    ActionChains(driver).send_keys("0").perform()
    return page, server, network


def _stats(name: str, values: list[float]) -> str:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return (f"{name:>8}: median {statistics.median(values):7.1f} ms   p90 {p90:7.1f} ms   "
            f"max {max(values):7.1f} ms   (n={len(values)})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--changes", type=int, default=30, help="slider changes timed (default 30)")
    ap.add_argument("--drags", type=int, default=30,
                    help="edges dragged in the strip and timed (default 30; 0: none)")
    ap.add_argument("--screenshot", type=Path, help="save a picture of the page here")
    ap.add_argument("--settle", type=float, default=20.0,
                    help="seconds the viewer is given before the picture (default 20)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench-annotate-"))
    truth = write_bag(work / "synthetic_leaf1.bag", BagSpec(width=160, height=120, fps=10.0))
    env = headless_env(work / "xdg")
    # Started in the work folder with relative paths: the page (and the picture) names the
    # bag and its label file as a user who typed them would see them.
    run = Annotate([truth.path.name, "--labels-dir", "labels"], env, cwd=str(work))
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for arg in CHROME_ARGS:
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    try:
        run.wait_for(r"^ready", 120)
        driver.get(run.url)
        _wait(driver, "window.annotatePage.events.some(e => e.type === 'recording_open')", 90)
        _wait(driver, "window.annotatePage.editable && window.annotatePage.strip?.data", 300)
        time.sleep(2.0)
        server, save = [], []
        # alpha_offset over values not seen before (no cached segmentation), on its slider's
        # steps of 0.01.
        for i in range(args.changes):
            answer = _set_slider(driver, "alpha_offset", round(0.16 + 0.01 * i, 2))
            server.append(answer["shown_ms"])
            save.append(answer["save_ms"])
        page = driver.execute_script("return window.annotatePage.latencies")[-args.changes:]
        network = driver.execute_script(
            "return window.annotatePage.networkLatencies")[-args.changes:]
        print(f"{args.changes} slider changes (alpha_offset 0.16, 0.17, ...), "
              f"15 s bag, chromium {driver.capabilities.get('browserVersion')}:")
        print(_stats("server", server))
        print(_stats("save", save))
        print(_stats("page", page))
        if len(network) == len(page):
            print(_stats("network", network))
        print("page, each (ms): " + " ".join(f"{v:.0f}" for v in page))
        if args.drags:
            dragged, drag_server, drag_network = _drags(driver, args.drags)
            print(f"{args.drags} edge drags in the strip (release -> lane redrawn):")
            print(_stats("drag", dragged))
            print(_stats("drag server", drag_server))
            if len(drag_network) == len(dragged):
                print(_stats("drag network", drag_network))
            print("drag, each (ms): " + " ".join(f"{v:.0f}" for v in dragged))
        if args.screenshot:
            _set_slider(driver, "alpha_offset", 0.15)
            (c0, c1) = truth.contacts_s[1]
            middle = round((c0 + c1) / 2, 3)
            driver.execute_script(f"window.annotatePage.seekTo({middle})")
            time.sleep(1.5)
            _click(driver, "button[data-edit=split]")
            driver.execute_script(f"window.annotatePage.seekTo({middle + 0.6})")
            time.sleep(1.5)
            driver.execute_script("document.getElementById('relabel-class').value = 'twig'")
            _click(driver, "button[data-edit=relabel]")
            time.sleep(args.settle)  # the viewer (software WebGL here) catches up
            png = driver.get_screenshot_as_png()
            image = Image.open(io.BytesIO(png)).convert("RGB").quantize(256)
            args.screenshot.parent.mkdir(parents=True, exist_ok=True)
            image.save(args.screenshot, optimize=True)
            print(f"saved {args.screenshot} ({args.screenshot.stat().st_size // 1024} KiB)")
    finally:
        driver.quit()
        run.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

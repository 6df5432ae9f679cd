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

* **strip**: from the ``change`` event to the editing strip drawn with the new generation's
  data (its lanes and threshold lines): the slider change as the user sees it in the page;
* **edit**: a split of a contact at its middle, then the merge that undoes it, from the
  click to the page holding the server's answer (the strip's lane redrawn with it), and the
  server's part of each (**edit server**);
* **tree RSS**: the resident memory of ``contact-viewer annotate`` and every process it
  started (its gRPC server runs inside it), summed and sampled every 0.2 s
  (``tree_rss.TreeRss``): the peak from the start to the last measurement.

    .venv/bin/python benchmarks/bench_annotate.py [--changes 30] [--drags 30] [--edits 10]
        [--bag BAG] [--screenshot docs/images/annotate.png]
    .venv/bin/python benchmarks/bench_annotate.py --api --bag BAG [--changes 20] [--edits 10]

``--bag`` measures an existing bag (e.g. the long ones of ``benchmarks/bench_long.py``, in
``/tmp/contact-viewer-bench/``) instead of the synthetic 15 s one; its label file goes to
a temporary folder. ``--api`` drives the page's HTTP API without a browser
(:func:`measure_live`, which gives its figures as a dict for other benchmarks' tables): a
headless chromium ingesting a long recording with software WebGL hangs a 2-core machine.

``--screenshot`` then splits the second contact at its middle, relabels its second half as
twig, puts the cursor in it and saves a picture of the whole page (a PNG of at most 256
colours). Timings on a shared 2-core machine are noisy: look at the spread.
"""

from __future__ import annotations

import argparse
import io
import json
import queue
import re
import statistics
import sys
import tempfile
import time
import urllib.request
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
from tree_rss import TreeRss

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
    for _ in range(24):  # zoomed in to ~1.9 s (three halvings of a 15 s bag)
        if driver.execute_script("const s = window.annotatePage.strip; return s.t1 - s.t0") < 2.0:
            break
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


#: Wraps the strip's setData once: when (performance.now()) and for which generation it
#: last took the server's rows.
_WATCH_STRIP = """
const s = window.annotatePage.strip;
if (s && !s.benchWatched) {
  const setData = s.setData.bind(s);
  s.setData = (data, url) => { setData(data, url); s.benchDataAt = performance.now();
                               s.benchGeneration = data.generation; };
  s.benchWatched = true;
}
"""


def _slider_changes(driver: Any, n: int) -> tuple[list[float], list[float], list[float]]:
    """``n`` changes of alpha_offset over values not seen before (no cached segmentation),
    on its slider's steps of 0.01; (server ms, save ms, strip ms: the change event to the
    strip drawn with the new generation's rows)."""
    driver.execute_script(_WATCH_STRIP)
    server, save, strip = [], [], []
    for i in range(n):
        started = driver.execute_script("return performance.now()")
        answer = _set_slider(driver, "alpha_offset", round(0.16 + 0.01 * i, 2))
        generation = answer["state"]["generation"]
        _wait(driver, f"window.annotatePage.strip.benchGeneration === {generation}", 30)
        # setData draws at once (Strip.draw is synchronous): when it returned, the lanes
        # and thresholds of the new generation were drawn.
        drawn = driver.execute_script("return window.annotatePage.strip.benchDataAt")
        server.append(answer["shown_ms"])
        save.append(answer["save_ms"])
        strip.append(drawn - started)
    return server, save, strip


def _edits(driver: Any, n: int) -> tuple[list[float], list[float]]:
    """``n`` edits: the first long contact split at its middle, then merged back (and so on);
    (page ms: click to the answer in the page, server ms)."""
    intervals = driver.execute_script("return window.annotatePage.state.intervals")
    contact = next(s for s in intervals if s["contact"] and s["end_s"] - s["start_s"] > 0.5)
    middle = round((contact["start_s"] + contact["end_s"]) / 2, 3)
    driver.execute_script(f"window.annotatePage.seekTo({middle})")
    time.sleep(1.0)
    done = len(driver.execute_script("return window.annotatePage.latencies"))
    server = []
    for k in range(n):
        if k % 2 == 0:
            _click(driver, "button[data-edit=split]")
        else:  # the merge acts at the cursor: on the first half, merging the second back
            driver.execute_script(f"window.annotatePage.seekTo({middle - 0.1})")
            _click(driver, "button[data-edit=merge]")
            driver.execute_script(f"window.annotatePage.seekTo({middle})")
        answer = driver.execute_script("return window.annotatePage.lastAnswer")
        if not answer["ok"]:
            raise SystemExit(f"refused: {answer['message']}")
        server.append(answer["shown_ms"])
    page: list[float] = driver.execute_script("return window.annotatePage.latencies")[done:]
    return page, server


def _stats(name: str, values: list[float]) -> str:
    ordered = sorted(values)
    p90 = ordered[min(len(ordered) - 1, round(0.9 * (len(ordered) - 1)))]
    return (f"{name:>12}: median {statistics.median(values):7.1f} ms   p90 {p90:7.1f} ms   "
            f"max {max(values):7.1f} ms   (n={len(values)})")


def _open(args: list[str], work: Path) -> tuple[Annotate, Any, TreeRss, float]:
    """annotate started, its page open and editable in chromium; (run, driver, tree RSS
    sampler, seconds from the start to ``ready``)."""
    env = headless_env(work / "xdg")
    started = time.monotonic()
    # Started in the work folder with relative paths: the page (and the picture) names the
    # bag and its label file as a user who typed them would see them.
    run = Annotate(args, env, cwd=str(work))
    rss = TreeRss(run.proc.pid).start()
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for arg in CHROME_ARGS:
        options.add_argument(arg)
    try:
        run.wait_for(r"^ready", 300)
        ready_s = time.monotonic() - started
        driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    except BaseException:
        rss.stop()
        run.stop()
        raise
    try:
        driver.get(run.url)
        _wait(driver, "window.annotatePage.events.some(e => e.type === 'recording_open')", 90)
        _wait(driver, "window.annotatePage.editable && window.annotatePage.strip?.data", 300)
    except BaseException:
        driver.quit()
        rss.stop()
        run.stop()
        raise
    time.sleep(2.0)
    return run, driver, rss, ready_s


def _get(run: Annotate, what: str) -> bytes:
    """``GET api/WHAT`` as the page fetches it (the strip's rows, the mel image)."""
    with urllib.request.urlopen(f"{run.base}/{run.token}/api/{what}", timeout=120) as r:
        body: bytes = r.read()
    return body


def _api_action(run: Annotate, action: dict[str, Any]) -> dict[str, Any]:
    status, answer = run.api("action", action)
    if status != 200 or not answer.get("ok"):
        raise SystemExit(f"refused ({status}): {answer.get('message')}")
    return answer


def _printed(run: Annotate, pattern: str) -> bool:
    """Whether ``run`` printed a line matching ``pattern`` so far (its output read up to now,
    without waiting)."""
    while True:
        try:
            line = run.lines.get_nowait()
        except queue.Empty:
            break
        if line is None:  # it ended: leave the end for wait_for
            run.lines.put(None)
            break
        run.seen.append(line)
    return any(re.search(pattern, line) for line in run.seen)


def measure_live(bag: Path, *, changes: int = 20, edits: int = 10) -> dict[str, float]:
    """``contact-viewer annotate BAG`` driven through its page's HTTP API (no browser: the
    web viewer's own ingestion of a long recording is not ours to time, and a headless
    chromium ingesting it hangs a loaded 2-core machine), as the page calls it.

    Returns:
        ``ready_s``: the start to the ``ready`` line; ``slider_median_ms`` /
        ``slider_max_ms``: a slider change (``set alpha_offset``, values not seen before) to
        the strip's rows of the new generation fetched (what the page has before it redraws
        the lanes; the session's re-segmentation, logging, flush and save included);
        ``edit_ms`` (median) / ``edit_max_ms``: a split at a contact's middle or the merge
        back, request to answer; ``edit_server_ms``: the server's part of those (the
        session's ``shown_ms``); ``tree_rss_mb``: peak RSS of annotate and its children
        (its gRPC server runs inside it), MB, sampled every 0.2 s from the start.
    """
    with tempfile.TemporaryDirectory(prefix="bench-annotate-") as tmp:
        work = Path(tmp)
        env = headless_env(work / "xdg")
        started = time.monotonic()
        run = Annotate([str(Path(bag).resolve()), "--labels-dir", "labels"], env, cwd=str(work))
        rss = TreeRss(run.proc.pid).start()
        try:
            run.wait_for(r"^ready", 300)
            ready_s = time.monotonic() - started
            state = run.wait_phase("ready", 300)
            _get(run, "strip")
            _get(run, "mel.png")  # the page loads it once: its memory counts
            slider = []
            for i in range(changes):
                t0 = time.perf_counter()
                _api_action(run, {"op": "set", "param": "alpha_offset",
                                  "value": round(0.16 + 0.01 * i, 2)})
                _get(run, "strip")
                slider.append((time.perf_counter() - t0) * 1e3)
            contact = next(s for s in state["intervals"]
                           if s["contact"] and s["end_s"] - s["start_s"] > 0.5)
            middle = round((contact["start_s"] + contact["end_s"]) / 2, 3)
            edit, server = [], []
            for k in range(edits):
                action = ({"op": "edit", "name": "split", "t": middle} if k % 2 == 0 else
                          {"op": "edit", "name": "merge", "t": middle - 0.1})
                t0 = time.perf_counter()
                answer = _api_action(run, action)
                edit.append((time.perf_counter() - t0) * 1e3)
                server.append(float(answer["shown_ms"]))
            # The camera frames follow the session (its own pass, after ready): the tree's
            # peak is taken with all of them sent.
            timed_during_frames = 0 if _printed(run, r"^camera frames: ") else changes + edits
            run.wait_for(r"^camera frames: ", 600)
            frames_s = time.monotonic() - started
        finally:
            rss.stop()
            run.stop()
    return {"ready_s": ready_s, "frames_s": frames_s,
            "timed_during_frames": float(timed_during_frames),
            "slider_median_ms": statistics.median(slider),
            "slider_max_ms": max(slider), "edit_ms": statistics.median(edit),
            "edit_max_ms": max(edit), "edit_server_ms": statistics.median(server),
            "tree_rss_mb": rss.peak_mb}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", type=Path, help="measure this bag (default: a synthetic 15 s one)")
    ap.add_argument("--changes", type=int, default=30, help="slider changes timed (default 30)")
    ap.add_argument("--drags", type=int, default=30,
                    help="edges dragged in the strip and timed (default 30; 0: none)")
    ap.add_argument("--edits", type=int, default=10,
                    help="split / merge edits timed (default 10; 0: none)")
    ap.add_argument("--screenshot", type=Path, help="save a picture of the page here")
    ap.add_argument("--settle", type=float, default=20.0,
                    help="seconds the viewer is given before the picture (default 20)")
    ap.add_argument("--api", action="store_true",
                    help="drive the page's HTTP API, no browser (measure_live; with --bag)")
    args = ap.parse_args()
    if args.api:
        bag = args.bag
        if bag is None:
            raise SystemExit("--api needs --bag")
        figures = measure_live(bag, changes=args.changes, edits=args.edits)
        print(f"{bag.name}, through the HTTP API ({args.changes} slider changes, "
              f"{args.edits} edits):")
        for key, value in figures.items():
            print(f"  {key:18s} {value:9.1f}")
        return 0
    work = Path(tempfile.mkdtemp(prefix="bench-annotate-"))
    truth = None
    if args.bag is None:
        truth = write_bag(work / "synthetic_leaf1.bag", BagSpec(width=160, height=120, fps=10.0))
        bag_name, what = truth.path.name, "15 s bag"
    else:
        bag_name, what = str(args.bag.resolve()), str(args.bag.name)
    run, driver, rss, ready_s = _open([bag_name, "--labels-dir", "labels"], work)
    try:
        print(f"ready {ready_s:.2f} s after the start ({what})")
        server, save, strip = _slider_changes(driver, args.changes)
        page = driver.execute_script("return window.annotatePage.latencies")[-args.changes:]
        network = driver.execute_script(
            "return window.annotatePage.networkLatencies")[-args.changes:]
        print(f"{args.changes} slider changes (alpha_offset 0.16, 0.17, ...), "
              f"{what}, chromium {driver.capabilities.get('browserVersion')}:")
        print(_stats("server", server))
        print(_stats("save", save))
        print(_stats("page", page))
        if len(network) == len(page):
            print(_stats("network", network))
        print(_stats("strip", strip))
        print("strip, each (ms): " + " ".join(f"{v:.0f}" for v in strip))
        if args.edits:
            edited, edit_server = _edits(driver, args.edits)
            print(f"{args.edits} edits (split at a contact's middle, merge back):")
            print(_stats("edit", edited))
            print(_stats("edit server", edit_server))
        if args.drags:
            dragged, drag_server, drag_network = _drags(driver, args.drags)
            print(f"{args.drags} edge drags in the strip (release -> lane redrawn):")
            print(_stats("drag", dragged))
            print(_stats("drag server", drag_server))
            if len(drag_network) == len(dragged):
                print(_stats("drag network", drag_network))
            print("drag, each (ms): " + " ".join(f"{v:.0f}" for v in dragged))
        print(f"tree RSS (annotate and its children): peak {rss.peak_mb:.0f} MB, "
              f"last {rss.last_mb:.0f} MB")
        if args.screenshot and truth is not None:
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
        rss.stop()
        run.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

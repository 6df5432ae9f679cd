"""How fast the dataset page (``contact-viewer annotate DIR``) lists 300 bags.

Writes 300 short synthetic bags (4-6 s, two embodiments; ``tests/support/dataset_bags.py``)
once into a cache folder and segments 240 of them (``contact-viewer segment``'s library,
which also fills the summary cache), then times

* **cold**: the table built with no summary cache (every bag fingerprinted, every label file
  read, the 60 bags without one opened for their index's duration);
* **warm**: the table built again from the cache (what a second ``annotate DIR`` does);
* **page** (``--browser``, needs chromium): ``contact-viewer annotate DIR --no-browser``
  started, its page loaded in headless chromium, until the 300 rows are in the document
  (``window.datasetPage.ready``), each repeat a fresh page load.

    .venv/bin/python benchmarks/bench_dataset_page.py [--bags 300] [--repeat 5] [--browser]

Reports the median of ``--repeat`` runs (and the range). The bags stay in ``--cache``
(default ``$TMPDIR/contact-viewer-bench-dataset``) for the next run. Timings on a shared
2-core machine are noisy: look at the spread.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from dataset_bags import write_dataset

from contact_viewer.annotate.dataset import DatasetTable
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.settings import BagSettings
from contact_viewer.session.summary_cache import SummaryCache, cache_path


def _median(label: str, times: list[float]) -> str:
    return (f"{label}: median {statistics.median(times):.3f} s "
            f"(min {min(times):.3f}, max {max(times):.3f}, n={len(times)})")


def _timed(work: Callable[[], object], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        started = time.perf_counter()
        work()
        out.append(time.perf_counter() - started)
    return out


def prepare(folder: Path, n: int) -> tuple[list[Path], Path]:
    """The bags (written once) and their labels folder (segmented once, 80 %)."""
    started = time.perf_counter()
    bags = write_dataset(folder / "bags", n)
    labels = folder / "labels"
    done = folder / f"segmented-{n}"
    if not done.exists():
        segment_bags(sorted(bags)[: n * 4 // 5], SegmentSettings(
            session=BagSettings(labels_dir=labels), jobs=0))
        done.write_text("ok\n")
    print(f"{n} bags ready in {folder} ({time.perf_counter() - started:.1f} s)", flush=True)
    return bags, labels


def page_times(folder: Path, labels: Path, repeat: int, n: int) -> list[float]:
    from annotate_harness import Annotate
    from child_env import headless_env
    from page_driver import MISSING, start_chromium

    if MISSING:
        raise SystemExit(f"--browser: {MISSING}")
    env = headless_env()
    run = Annotate([str(folder / "bags"), "--labels-dir", str(labels)], env)
    driver = start_chromium(1600, 900)
    times = []
    try:
        for _ in range(repeat):
            driver.get("about:blank")
            started = time.perf_counter()
            driver.get(run.url)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                rows = driver.execute_script(
                    "return window.datasetPage?.ready && "
                    "document.querySelectorAll('#bags tbody tr').length")
                if rows:
                    break
                time.sleep(0.02)
            else:
                raise SystemExit("the dataset page did not appear within 60 s")
            times.append(time.perf_counter() - started)
            if rows != n:
                raise SystemExit(f"the page shows {rows} rows, not {n}")
    finally:
        driver.quit()
        run.stop()
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bags", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cache", type=Path, default=Path(
        os.environ.get("TMPDIR") or tempfile.gettempdir()) / "contact-viewer-bench-dataset")
    ap.add_argument("--browser", action="store_true", help="also time the page in chromium")
    args = ap.parse_args()
    folder = args.cache / f"n{args.bags}"
    bags, labels = prepare(folder, args.bags)
    summaries = cache_path(labels)

    def cold() -> None:
        summaries.unlink(missing_ok=True)
        DatasetTable(bags, labels, SummaryCache(summaries))

    def warm() -> None:
        table = DatasetTable(bags, labels, SummaryCache(summaries))
        json.dumps(table.payload())

    results = [_median("cold (no summary cache)", _timed(cold, args.repeat)),
               _median("warm (table + JSON from the cache)", _timed(warm, args.repeat))]
    if args.browser:
        results.append(_median("page in chromium (load to rows shown)",
                               page_times(folder, labels, args.repeat, args.bags)))
    print(f"dataset page, {args.bags} bags:")
    for line in results:
        print("  " + line)


if __name__ == "__main__":
    main()

"""Audio-format diagnosis: how often the top-ranked reading of a bag without AudioInfo is the
true one, and what ``--audio-format auto`` makes of it.

Usage::

    .venv/bin/python benchmarks/bench_diagnose.py [--embodiment probe robot]
                                                  [--duration 4] [--json]

Writes (into a temporary folder) one bag per coding of ``SAMPLE_FORMATS`` x 1-2 channels x
16 / 22.05 / 44.1 / 48 kHz, without AudioInfo (``tests/support/format_bags.py``: the
synthetic sounds, a twig contact at 1.5-2.5 s, 1024-frame messages received at their
buffer's end + 1 ms). For each bag:

* ``top``: the best of ``streams.diagnose.rank_readings`` over every coding x rate x
  channel count, on the sample the reader checks (the first ``CHECK_SAMPLE_BYTES`` of
  payload, the byte rate of the messages in the first ``CHECK_SPAN_S``), is the true reading;
* ``auto``: ``read_bag`` with ``audio_format="auto"`` read it as the true reading (``right``),
  refused it as unclear (``unclear``), or chose another (``WRONG``).

Prints a table per embodiment (rows: coding; columns: rate x channels; a cell is ``ok``
when top and auto are right, else what went wrong) and the counts. Also the median time of
one ranking. Not a timing benchmark otherwise.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "support"))

from format_bags import write_format_bag
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.errors import StreamError
from contact_viewer.streams.audio import (
    CHECK_MESSAGES,
    CHECK_SAMPLE_BYTES,
    CHECK_SPAN_S,
    SAMPLE_FORMATS,
)
from contact_viewer.streams.diagnose import Reading, rank_readings
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.reading_check import message_bytes_per_s

RATES = (16000, 22050, 44100, 48000)
CHANNELS = (1, 2)


def _checked_sample(path: Path) -> tuple[bytes, float | None]:
    """The first payload bytes and the messages' byte rate, as the reader's check takes them."""
    sample = bytearray()
    early: list[tuple[int, int]] = []
    received = 0
    with AnyReader([path], default_typestore=typestore_with_audio(1)) as reader:
        for conn, t_ns, raw in reader.messages():
            payload = bytes(reader.deserialize(raw, conn.msgtype).data)
            early.append((t_ns, received))
            received += len(payload)
            sample += payload
            if len(early) >= CHECK_MESSAGES and t_ns - early[0][0] >= CHECK_SPAN_S * 1e9:
                break
    return bytes(sample[:CHECK_SAMPLE_BYTES]), message_bytes_per_s(early)


def run(embodiment: str, duration_s: float, folder: Path) -> dict[str, Any]:
    cells: dict[str, dict[str, str]] = {}
    counts = {"bags": 0, "top_right": 0, "auto_right": 0, "auto_unclear": 0, "auto_wrong": 0}
    times: list[float] = []
    for fmt in SAMPLE_FORMATS:
        cells[fmt] = {}
        for rate in RATES:
            for channels in CHANNELS:
                truth = Reading(fmt, rate, channels)
                bag = write_format_bag(folder / f"{embodiment}_{fmt}_{rate}_{channels}.bag",
                                       truth, duration_s=duration_s, embodiment=embodiment,
                                       seed=rate + channels)
                sample, bytes_per_s = _checked_sample(bag.path)
                start = time.perf_counter()
                top = rank_readings(sample, bytes_per_s=bytes_per_s)[0].reading
                times.append(time.perf_counter() - start)
                try:
                    audio = read_bag(bag.path, ReadOptions(audio_format="auto")).audio
                    assert audio is not None
                    chosen = Reading(audio.format, audio.sample_rate, audio.channels)
                    auto = "right" if chosen == truth else f"WRONG {chosen}"
                except StreamError:
                    auto = "unclear"
                counts["bags"] += 1
                counts["top_right"] += top == truth
                counts["auto_right"] += auto == "right"
                counts["auto_unclear"] += auto == "unclear"
                counts["auto_wrong"] += auto.startswith("WRONG")
                cell = "ok" if top == truth and auto == "right" else (
                    f"top {top}" if top != truth else auto)
                cells[fmt][f"{rate / 1000:g}k x{channels}"] = cell
    return {"embodiment": embodiment, "cells": cells, "counts": counts,
            "median_rank_s": statistics.median(times)}


def _print(result: dict[str, Any]) -> None:
    cells = result["cells"]
    columns = list(next(iter(cells.values())))
    print(f"\n{result['embodiment']}: top-ranked reading right in "
          f"{result['counts']['top_right']}/{result['counts']['bags']} bags; auto: "
          f"{result['counts']['auto_right']} right, {result['counts']['auto_unclear']} "
          f"refused as unclear, {result['counts']['auto_wrong']} wrong; one ranking "
          f"{result['median_rank_s'] * 1e3:.0f} ms (median)")
    print("| coding | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for fmt, row in cells.items():
        print(f"| {fmt} | " + " | ".join(row[c] for c in columns) + " |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--embodiment", nargs="+", default=["probe", "robot"],
                        choices=["probe", "robot"])
    parser.add_argument("--duration", type=float, default=4.0, help="seconds a bag")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        results = [run(e, args.duration, Path(tmp)) for e in args.embodiment]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for result in results:
            _print(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

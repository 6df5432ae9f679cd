"""Audio clock: planted contact boundaries vs segmented ones, old and new stamp convention.

Usage::

    .venv/bin/python benchmarks/bench_clock.py [--bags 12] [--buffers 1024 4096 8192]
                                               [--latency-ms 3] [--preset paper] [--json]

Writes (into a temporary folder) synthetic 15 s bags the way real recorders write them: no
AudioInfo, each audio message received when its buffer is full (at the buffer's end) plus
``--latency-ms`` of transport latency, contacts at known times (the demo's random contacts,
classes cycling leaf, twig, trunk), 22.05 kHz mono S16LE, tiny camera. Each bag is read
once with the reader (``read_bag``) and segmented once (``segment_audio``); the segmented
contact intervals are then put on the bag clock two ways:

* ``before``: the old convention, sample 0 at the first audio message's receive time
  (the first receive time is read from the bag with plain rosbags);
* ``after``: the reader's ``t0`` (sample 0 one buffer before the first receive time).

For every planted contact the segmented interval overlapping it most is matched; the
boundary error is segmented minus planted (start and end), in ms. Prints, per buffer size,
the median and worst |error| and the median signed error, before and after, and the clock
error of sample 0 itself (reader ``t0`` minus the planted time of sample 0).
Not a timing benchmark: the figures do not depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

DURATION_S = 15.0
CLASSES = ("leaf", "twig", "trunk")


def _first_receive_ns(path: Path, topic: str) -> int:
    from rosbags.highlevel import AnyReader

    from contact_viewer.bag.msgdefs import typestore_with_audio

    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for _, t_ns, _ in reader.messages(connections=conns):
            return int(t_ns)
    raise SystemExit(f"{path}: no {topic} messages")


def _errors(planted: tuple[tuple[float, float], ...], found: list[tuple[float, float]],
            offset_s: float) -> tuple[list[float], int]:
    """Signed boundary errors (s) of the matched contacts, and how many were not found."""
    errors: list[float] = []
    missed = 0
    for start, end in planted:
        overlaps = [(min(end, e + offset_s) - max(start, s + offset_s), s, e) for s, e in found]
        overlaps = [o for o in overlaps if o[0] > 0]
        if not overlaps:
            missed += 1
            continue
        _, s, e = max(overlaps)
        errors += [s + offset_s - start, e + offset_s - end]
    return errors, missed


def run(bags: int, buffers: list[int], latency_ms: float, preset_name: str) -> dict[str, Any]:
    from contact_viewer.segments.params import preset
    from contact_viewer.segments.segment import segment_audio
    from contact_viewer.streams.read import read_bag
    from contact_viewer.synthetic import BagSpec, write_bag
    from contact_viewer.synthetic.demo import demo_contacts

    params = preset(preset_name)
    results: dict[str, Any] = {"bags": bags, "latency_ms": latency_ms, "preset": preset_name,
                               "sample_rate": 22050, "buffers": {}}
    with tempfile.TemporaryDirectory(prefix="bench-clock-") as tmp:
        for spm in buffers:
            before: list[float] = []
            after: list[float] = []
            t0_err: list[float] = []
            missed = 0
            n_contacts = 0
            for i in range(bags):
                label = CLASSES[i % 3]
                contacts = demo_contacts(DURATION_S, np.random.default_rng([i, 7]))
                spec = BagSpec(label=label, contacts=contacts, duration_s=DURATION_S, seed=i,
                               samples_per_message=spm, audio_info=False,
                               audio_latency_ns=round(latency_ms * 1e6), width=32, height=24)
                truth = write_bag(Path(tmp) / f"clock_{label}{spm}_{i:03d}.bag", spec)
                data = read_bag(truth.path)
                assert data.audio is not None
                result = segment_audio(data.audio.mono, data.audio.sample_rate, params=params,
                                       label=label)
                found = [(s.start_s, s.end_s) for s in result.segments if s.contact]
                old_offset = (_first_receive_ns(truth.path, "/audio") - data.start_ns) / 1e9
                errs_old, _ = _errors(truth.contacts_s, found, old_offset)
                errs_new, miss = _errors(truth.contacts_s, found, data.audio_offset_s)
                before += errs_old
                after += errs_new
                missed += miss
                n_contacts += len(truth.contacts_s)
                t0_err.append((data.audio.t0_ns - truth.audio_t0_ns) / 1e6)

            def stats(errors: list[float]) -> dict[str, float]:
                ms = np.asarray(errors) * 1e3
                return {"median_abs_ms": round(float(np.median(np.abs(ms))), 2),
                        "worst_abs_ms": round(float(np.max(np.abs(ms))), 2),
                        "median_signed_ms": round(float(np.median(ms)), 2)}

            results["buffers"][str(spm)] = {
                "buffer_ms": round(spm / 22050 * 1e3, 2),
                "contacts": n_contacts, "missed": missed, "boundaries": len(after),
                "before": stats(before), "after": stats(after),
                "t0_error_ms_after": round(statistics.median(t0_err), 3),
            }
    return results


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--bags", type=int, default=12, help="bags per buffer size")
    parser.add_argument("--buffers", type=int, nargs="+", default=[1024, 4096, 8192],
                        help="samples per audio message")
    parser.add_argument("--latency-ms", type=float, default=3.0,
                        help="transport latency added to every receive time")
    parser.add_argument("--preset", default="paper", help="segmentation preset")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = parser.parse_args()
    results = run(args.bags, args.buffers, args.latency_ms, args.preset)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{args.bags} bags per buffer size, 22050 Hz, receive = buffer end + "
          f"{args.latency_ms:g} ms, preset {args.preset}; |segmented - planted| boundary, ms")
    print(f"{'buffer':>14}  {'boundaries':>10}  {'before: median':>14} {'worst':>7} "
          f"{'signed':>7}  {'after: median':>13} {'worst':>7} {'signed':>7}  {'t0 err':>7}")
    for spm, r in results["buffers"].items():
        b, a = r["before"], r["after"]
        print(f"{spm:>6} ({r['buffer_ms']:>5.1f} ms)  {r['boundaries']:>10}  "
              f"{b['median_abs_ms']:>14.1f} {b['worst_abs_ms']:>7.1f} {b['median_signed_ms']:>7.1f}"
              f"  {a['median_abs_ms']:>13.1f} {a['worst_abs_ms']:>7.1f} "
              f"{a['median_signed_ms']:>7.1f}  {r['t0_error_ms_after']:>7.2f}"
              + (f"  ({r['missed']} of {r['contacts']} contacts not found)" if r["missed"]
                 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

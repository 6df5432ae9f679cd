"""Figures for reference denoising and quiet contacts (issue 7, items 1 and 3).

Usage::

    .venv/bin/python benchmarks/bench_denoise.py [--seeds 10] [--work DIR] [--no-demo]
                                                 [--json [PATH]]

Prints three tables, every number measured here on planted signals (nothing is taken from
the implementation's own reports except the demo's predictions):

1. **Hum reduction.** 10 s of an embodiment's noise with its steady hum ten (probe mains
   hum, 50-250 Hz) or five (robot motor whine, 180 Hz harmonics) times louder than nominal,
   a quiet leaf contact (6 dB below the noise) from 4 to 7 s. Gated against a reference of
   the same noise recorded apart (matching) and against the other embodiment's noise
   (wrong). Hum drop: band power (one numpy FFT) of the hum band before minus after, on a
   noise-only stretch; contact band: output minus the planted contact alone, 3-9 kHz, in the
   middle of the contact.
2. **Boundary errors of quiet contacts.** Leaf contacts 8 dB and twig contacts 9 dB above a
   steady probe floor, trunk contacts over the robot's loud motor hum (envelope contrast
   ~2.7), ``--seeds`` recordings each, both presets: planted contacts found (count exactly
   right), median and worst |found - planted| over every boundary, ms; and noise alone
   (probe, loud hum, robot, denoised): recordings with any contact. ``_before`` columns: the
   same recordings segmented as before the noise guard (``noise_k=0, min_contrast=3``).
3. **Robot transfer of the demo.** ``contact-viewer demo --model-demo --out DIR --no-viewer``
   without and with ``--config DIR/model-demo/contact-viewer.toml`` (each bag denoised
   against its embodiment's reference), each in its own fresh folder under ``--work``:
   macro F1 on the robot bags from ``report/predictions.csv`` (over the classes present in
   truth or prediction, scikit-learn's default) and ``report.json``'s own figure.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.params import PRESETS
from contact_viewer.segments.segment import segment_audio
from contact_viewer.signals.denoise import spectral_gate
from contact_viewer.synthetic.sounds import (
    CONTACT_RMS,
    background_noise,
    contact_sound,
    planted_signal,
)

ROOT = Path(__file__).resolve().parents[1]
CLI = str(Path(sys.executable).with_name("contact-viewer"))
TWO = ((3.0, 5.5), (9.0, 11.5))
FOUR = ((2.0, 4.0), (5.5, 7.5), (9.0, 10.8), (12.5, 14.0))
#: The segmentation before the noise guard: the paper's threshold and F_signal >= 3 F_noise.
OLD_GUARD = {"noise_k": 0.0, "min_contrast": 3.0}


def band_db(x: npt.NDArray[np.floating], sr: float, lo: float, hi: float) -> float:
    """Mean power in [lo, hi) Hz, dB, from one FFT of the whole stretch."""
    spec = np.fft.rfft(np.asarray(x, np.float64))
    f = np.fft.rfftfreq(len(x), 1.0 / sr)
    return float(10 * np.log10(np.sum(np.abs(spec[(f >= lo) & (f < hi)]) ** 2) / len(x)))


def hum_reduction() -> list[dict[str, Any]]:
    rows = []
    cases = (("probe", 22050, 10.0, (40.0, 300.0)), ("robot", 44100, 5.0, (150.0, 2100.0)))
    for embodiment, sr, gain, hum_band in cases:
        other = "robot" if embodiment == "probe" else "probe"
        noise = background_noise(10 * sr, sr, embodiment=embodiment,  # type: ignore[arg-type]
                                 rng=np.random.default_rng(0), hum_gain=gain)
        rms = float(np.sqrt(np.mean(noise.astype(np.float64) ** 2)))
        i0, i1 = 4 * sr, 7 * sr
        contact = contact_sound("leaf", i1 - i0, sr, np.random.default_rng(2))
        contact = contact * (0.5 * rms / CONTACT_RMS["leaf"])
        y = noise.copy()
        y[i0:i1] += contact
        refs = {
            "matching": background_noise(4 * sr, sr, embodiment=embodiment,  # type: ignore[arg-type]
                                         rng=np.random.default_rng(1), hum_gain=gain),
            "wrong": background_noise(4 * sr, sr, embodiment=other,  # type: ignore[arg-type]
                                      rng=np.random.default_rng(1), hum_gain=gain),
        }
        quiet = slice(sr, 3 * sr)
        inside = slice(i0 + sr // 2, i1 - sr // 2)
        planted = contact[inside.start - i0:inside.stop - i0]
        for name, ref in refs.items():
            out = spectral_gate(y, sr, ref)
            source = embodiment if name == "matching" else other
            rows.append({
                "noise": f"{embodiment} (hum x{gain:g})", "reference": f"{name} ({source})",
                "hum_drop_db": band_db(y[quiet], sr, *hum_band)
                - band_db(out[quiet], sr, *hum_band),
                "contact_band_change_db": band_db(out[inside], sr, 3000, 9000)
                - band_db(planted, sr, 3000, 9000),
            })
    return rows


def _boundary_errors(found: list[tuple[float, float]],
                     planted: tuple[tuple[float, float], ...]) -> list[float] | None:
    if len(found) != len(planted):
        return None
    return [abs(f - p) for pair, ppair in zip(found, planted, strict=True)
            for f, p in zip(pair, ppair, strict=True)]


def quiet_contacts(seeds: int) -> list[dict[str, Any]]:
    cases: list[tuple[str, dict[str, Any], tuple[tuple[float, float], ...]]] = [
        ("leaf 8 dB, probe floor", {"label": "leaf", "snr_db": 8.0, "sr": 22050,
                                    "duration_s": 15.0}, TWO),
        ("twig 9 dB, probe floor", {"label": "twig", "snr_db": 9.0, "sr": 22050,
                                    "duration_s": 15.0}, TWO),
        ("trunk, robot loud hum", {"label": "trunk", "snr_db": 8.5, "sr": 44100,
                                   "duration_s": 15.5, "embodiment": "robot",
                                   "hum_gain": 5.0}, FOUR),
    ]
    rows = []
    for preset in ("paper", "tree_classifier"):
        for name, spec, planted in cases:
            spec = dict(spec)
            sr, duration_s, label = spec.pop("sr"), spec.pop("duration_s"), spec.pop("label")
            errors: list[float] = []
            exact, old_exact, contrasts = 0, 0, []
            for seed in range(seeds):
                y = planted_signal(label, planted, duration_s, sr,
                                   rng=np.random.default_rng(seed), **spec)
                result = segment_audio(y, sr, params=PRESETS[preset], label=label)
                contrasts.append(result.contrast)
                found = [(s.start_s, s.end_s) for s in result.segments if s.contact]
                errs = _boundary_errors(found, planted)
                if errs is not None:
                    exact += 1
                    errors += errs
                before = segment_audio(y, sr, params=PRESETS[preset].replace(**OLD_GUARD),
                                       label=label)
                old_exact += len([s for s in before.segments if s.contact]) == len(planted)
            rows.append({"preset": preset, "case": name, "recordings": seeds,
                         "count_exact_before": old_exact, "count_exact": exact,
                         "median_contrast": statistics.median(contrasts),
                         "median_error_ms": 1000 * statistics.median(errors) if errors else None,
                         "worst_error_ms": 1000 * max(errors) if errors else None})
    return rows


def noise_alone(seeds: int) -> list[dict[str, Any]]:
    cases = [("probe", 22050, 1.0), ("probe", 22050, 10.0), ("robot", 44100, 1.0),
             ("robot", 44100, 5.0)]
    rows = []
    for preset in ("paper", "tree_classifier"):
        for embodiment, sr, gain in cases:
            for denoised in (False, True):
                hits = old_hits = 0
                ref = background_noise(5 * sr, sr, embodiment=embodiment,  # type: ignore[arg-type]
                                       rng=np.random.default_rng(999), hum_gain=gain)
                for seed in range(seeds):
                    y = planted_signal("leaf", (), 30.0, sr, rng=np.random.default_rng(seed),
                                       embodiment=embodiment,  # type: ignore[arg-type]
                                       hum_gain=gain)
                    if denoised:
                        y = spectral_gate(y, sr, ref)
                    result = segment_audio(y, sr, params=PRESETS[preset], label="leaf")
                    hits += any(s.contact for s in result.segments)
                    before = segment_audio(y, sr, params=PRESETS[preset].replace(**OLD_GUARD),
                                           label="leaf")
                    old_hits += any(s.contact for s in before.segments)
                rows.append({"preset": preset, "noise": f"{embodiment} hum x{gain:g}"
                             + (" denoised" if denoised else ""), "recordings": seeds,
                             "with_contact_before": old_hits, "with_contact": hits})
    return rows


def _macro_f1(predictions: Path) -> tuple[float, int]:
    """Macro F1 over the classes present in truth or prediction, and the window count."""
    with predictions.open() as f:
        rows = [(r["truth"], r["prediction"]) for r in csv.DictReader(f) if r["truth"]]
    classes = sorted({c for pair in rows for c in pair})
    f1s = []
    for c in classes:
        tp = sum(t == c and p == c for t, p in rows)
        fp = sum(t != c and p == c for t, p in rows)
        fn = sum(t == c and p != c for t, p in rows)
        f1s.append(2 * tp / (2 * tp + fp + fn) if tp + fp + fn else 0.0)
    return float(np.mean(f1s)), len(rows)


def robot_transfer(work: Path) -> list[dict[str, Any]]:
    rows = []
    for name in ("without reference", "with per-embodiment reference"):
        out = work / ("plain" if name.startswith("without") else "reference")
        if out.exists():
            shutil.rmtree(out)
        folder = out / "model-demo"
        argv = [CLI, "demo", "--model-demo", "--out", str(out), "--no-viewer"]
        if not name.startswith("without"):
            # The config is written with the bags: write them first, then run with it.
            from contact_viewer.synthetic.demo import DEMO_CONFIG, write_demo_bags

            write_demo_bags(folder, probe=6, robot=3, seed=0, width=160, height=120,
                            overwrite=True)
            argv += ["--config", str(folder / DEMO_CONFIG)]
        started = time.perf_counter()
        proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            sys.exit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        report = json.loads((folder / "report" / "report.json").read_text())
        macro, n = _macro_f1(folder / "report" / "predictions.csv")
        rows.append({"run": name, "command": " ".join(argv[1:]), "windows": n,
                     "macro_f1": macro,
                     "report_macro_f1": report["tables"]["multiclass"]["f1"],
                     "binary_f1": report["tables"]["binary"]["f1"],
                     "seconds": time.perf_counter() - started})
    return rows


def _table(rows: list[dict[str, Any]]) -> str:
    keys = list(rows[0])
    fmt = [[(f"{v:.2f}" if isinstance(v, float) else "-" if v is None else str(v))
            for v in (r[k] for k in keys)] for r in rows]
    widths = [max(len(k), *(len(r[i]) for r in fmt)) for i, k in enumerate(keys)]
    lines = ["  ".join(k.ljust(w) for k, w in zip(keys, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in fmt]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10, help="recordings per case")
    parser.add_argument("--work", type=Path, default=Path("/tmp/contact-viewer-bench-denoise"))
    parser.add_argument("--no-demo", action="store_true", help="skip the demo's robot transfer")
    parser.add_argument("--json", nargs="?", const="-", default=None, metavar="PATH")
    args = parser.parse_args()
    results: dict[str, Any] = {"hum_reduction": hum_reduction(),
                               "quiet_contacts": quiet_contacts(args.seeds),
                               "noise_alone": noise_alone(args.seeds)}
    if not args.no_demo:
        args.work.mkdir(parents=True, exist_ok=True)
        results["robot_transfer"] = robot_transfer(args.work)
    for name, rows in results.items():
        print(f"\n## {name}\n{_table(rows)}")
    if args.json is not None:
        text = json.dumps(results, indent=2)
        if args.json == "-":
            print(text)
        else:
            Path(args.json).write_text(text)


if __name__ == "__main__":
    main()

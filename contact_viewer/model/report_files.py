"""An evaluation report's files (:func:`write_report`): ``predictions.csv``, ``report.json``,
``report.md`` (``model.summary``), ``confusion.png``, ``confusion_binary.png`` and
``window_map.csv`` (``model.window_map``); see ``model.report`` for what each holds."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from contact_viewer.fsio import atomic_write_bytes
from contact_viewer.model.bagpass import BagPredictions
from contact_viewer.model.confusion import confusion_picture
from contact_viewer.model.report import (
    BINARY_CONFUSION_FILE,
    CONFUSION_FILE,
    MAP_FILE,
    PREDICTIONS_FILE,
    REPORT_FILE,
    TABLES_FILE,
    EvaluationReport,
    trial_name,
)
from contact_viewer.model.summary import summary_markdown


def prediction_rows(results: Sequence[BagPredictions]) -> list[dict[str, Any]]:
    """One dict per window of every trial, in the ``predictions.csv`` column order."""
    rows = []
    for r in results:
        probs = r.predictions.probabilities
        pred = r.predicted
        conf = r.predictions.confidence
        for i in range(len(r.windows)):
            start_s, end_s = r.span_s(i)
            row: dict[str, Any] = {
                "bag": trial_name(r), "t_start_s": round(start_s, 6),
                "t_end_s": round(end_s, 6), "truth": r.truth[i] or "",
                "prediction": pred[i], "confidence": round(float(conf[i]), 6)}
            for j, c in enumerate(r.classes):
                row[f"p_{c}"] = round(float(probs[i, j]), 6)
            rows.append(row)
    return rows


def predictions_columns(classes: Sequence[str]) -> list[str]:
    return ["bag", "t_start_s", "t_end_s", "truth", "prediction", "confidence",
            *(f"p_{c}" for c in classes)]


def write_report(out_dir: Path, report: EvaluationReport) -> list[Path]:
    """Write the report's files into ``out_dir`` (created; each file replaced atomically)."""
    import io

    from PIL import Image

    out_dir = Path(out_dir)
    written = []
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=predictions_columns(report.classes),
                            lineterminator="\n")
    writer.writeheader()
    writer.writerows(prediction_rows(report.results))
    for name, data in (
        (PREDICTIONS_FILE, buf.getvalue().encode()),
        (REPORT_FILE, (json.dumps(report.to_dict(), indent=2) + "\n").encode()),
        (TABLES_FILE, summary_markdown(report).encode()),
    ):
        atomic_write_bytes(out_dir / name, data)
        written.append(out_dir / name)
    m = report.metrics
    for name, picture in (
        (CONFUSION_FILE, confusion_picture(m.confusion, m.classes, title="confusion (windows)")),
        (BINARY_CONFUSION_FILE, confusion_picture(m.binary.confusion, ("contact", "no_contact"),
                                                  title="binary confusion (windows)")),
    ):
        png = io.BytesIO()
        Image.fromarray(picture).save(png, format="PNG")
        atomic_write_bytes(out_dir / name, png.getvalue())
        written.append(out_dir / name)
    if report.window_map is not None:
        from contact_viewer.model.window_map import map_csv

        atomic_write_bytes(out_dir / MAP_FILE, map_csv(report.window_map).encode())
        written.append(out_dir / MAP_FILE)
    return written

"""One planted contact reads the same seconds from the bag's start in every text the tool
writes: the label file, ``segment --json``, every export format, ``predictions.csv``,
``evaluate``'s printed report and its recording's error log; the bag's recording names the
model in ``/info``.

The bag is written as a real recorder writes it, with no AudioInfo and no force topic: its
first message is an audio buffer received at its end, so the audio's first sample lies one
4096-sample buffer (186 ms) BEFORE the bag's first message. A text that counted from the
first sample instead of the bag's start would be off by 186 ms, far more than the
tolerances below (one segmentation hop, one evaluation stride).

The model always predicts ``ambient`` (``tests/support/constant_model.py``), so every window
whose truth is the contact's class is an error, all with one confidence: the first error
listed is the first window of the contact.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import re
from pathlib import Path
from typing import Any

import pyarrow.compute as pc
import pytest
from command_bags import TOLERANCE_S, probe_spec
from constant_model import constant_features_model
from praatio import textgrid
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.labels_io import ExportSettings, export_label_files
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.view import ViewerOutput
from contact_viewer.labels.store import label_path
from contact_viewer.model.report import PREDICTIONS_FILE, REPORT_FILE, model_title
from contact_viewer.synthetic import BagTruth, write_bag
from contact_viewer.units import NS_PER_S

pytestmark = pytest.mark.usefixtures("isolated")

#: The evaluation's stride, seconds: the windows' grid resolves the contact's start this finely.
STRIDE_S = 0.05
#: One segmentation hop (512 samples at 22050 Hz), seconds.
HOP_S = 512 / 22050
#: The texts round to 1 µs (files) or 10 ms (the evaluation's "window a-b s").
FILE_DIGITS_S = 1.5e-6


@pytest.fixture(scope="module")
def truth(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    spec = dataclasses.replace(probe_spec(), wrench=False, contacts=((2.5, 4.5),))
    return write_bag(tmp_path_factory.mktemp("same_seconds") / "probe_leaf1.bag", spec)


def planted_start_s(truth: BagTruth) -> float:
    """The planted contact's first sample, in seconds from the bag's first message: the
    sample's bag time minus the bag's start."""
    i0 = truth.contact_samples[0][0]
    sample_ns = truth.audio_t0_ns + i0 * NS_PER_S / truth.sample_rate
    return (sample_ns - truth.start_ns) / NS_PER_S


def _contact_start(rows: list[tuple[float, str]], label: str) -> float:
    starts = [t for t, name in rows if name == label]
    assert starts, rows
    return starts[0]


def _export(bag: Path, fmt: str) -> str:
    run = export_label_files([bag], ExportSettings(format=fmt))
    assert run.failures == []
    return run.exported[0].text


def _rrd_texts(rrd: Path, entity: str, component: str, *, static: bool) -> list[str]:
    store = RrdReader(rrd).stream().collect()
    table = store.reader(index=None if static else paths.TIMELINE,
                         contents=entity).to_arrow_table()
    name = f"{entity}:{component}"
    assert name in table.column_names, table.column_names
    values = table.filter(pc.is_valid(table[name]))[name].to_pylist()
    return [v[0] if isinstance(v, list) else v for v in values]


@pytest.fixture(scope="module")
def evaluated(truth: BagTruth, tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[dict[str, Any], str, Path, Path]:
    """(segment's --json document, evaluate's printed text, its report folder, its
    recordings folder)."""
    root = tmp_path_factory.mktemp("evaluated")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CONTACT_VIEWER_CACHE", str(root / "cache"))
        mp.setenv("XDG_DATA_HOME", str(root / "xdg"))
        seg = segment_bags([truth.path], SegmentSettings())
        [result] = seg.results
        assert result.document is not None, result
        model = constant_features_model(root / "always_ambient", "ambient")
        printed = io.StringIO()
        run = evaluate([truth.path], EvaluateSettings(
            model=model, out=root / "report", stride_s=STRIDE_S,
            output=ViewerOutput(save=root / "rrd")), Progress(notes=printed))
        assert run.report is not None and run.failures == []
    return result.document, printed.getvalue(), root / "report", root / "rrd"


def test_the_bag_starts_after_the_audio(truth: BagTruth) -> None:
    assert (truth.start_ns - truth.audio_t0_ns) / NS_PER_S > 0.15
    assert planted_start_s(truth) == pytest.approx(truth.contacts_s[0][0], abs=1 / 22050)


def test_label_file_segment_json_and_every_export_agree_with_the_planted_start(
        truth: BagTruth, evaluated: tuple[dict[str, Any], str, Path, Path]) -> None:
    document = evaluated[0]
    planted = planted_start_s(truth)
    stored = json.loads(label_path(truth.path).read_text(encoding="utf-8"))
    in_file = _contact_start([(s["start_s"], s["label"]) for s in stored["segments"]
                              if s["contact"]], truth.label)
    assert abs(in_file - planted) <= TOLERANCE_S
    in_json = _contact_start([(s["start_s"], s["label"]) for s in document["segments"]
                              if s["contact"]], truth.label)
    starts = {"segment --json": in_json}
    for fmt, delimiter in (("csv", ","), ("tsv", "\t")):
        rows = list(csv.DictReader(io.StringIO(_export(truth.path, fmt)), delimiter=delimiter))
        starts[fmt] = _contact_start([(float(r["onset"]), r["label"]) for r in rows
                                      if r["contact"] == "1"], truth.label)
    exported = json.loads(_export(truth.path, "json"))
    starts["json"] = _contact_start([(float(r["start_s"]), r["label"])
                                     for r in exported["segments"] if r["contact"]], truth.label)
    starts["audacity"] = _contact_start(
        [(float(a), label) for a, _b, label in
         (line.split("\t") for line in _export(truth.path, "audacity").splitlines())],
        truth.label)
    grid = textgrid.openTextgrid(_write(truth.path.parent / "x.TextGrid",
                                        _export(truth.path, "textgrid")),
                                 includeEmptyIntervals=False)
    tier = grid.getTier(grid.tierNames[0])
    starts["textgrid"] = _contact_start([(e.start, e.label) for e in tier.entries], truth.label)
    for what, start in starts.items():
        assert abs(start - in_file) <= FILE_DIGITS_S, (what, start, in_file)


def _write(path: Path, text: str) -> str:
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_predictions_and_evaluation_texts_give_the_same_seconds(
        truth: BagTruth, evaluated: tuple[dict[str, Any], str, Path, Path]) -> None:
    _document, printed, report_dir, rrd_dir = evaluated
    stored = json.loads(label_path(truth.path).read_text(encoding="utf-8"))
    contact = next(s for s in stored["segments"] if s["contact"])
    planted = planted_start_s(truth)
    report = json.loads((report_dir / REPORT_FILE).read_text(encoding="utf-8"))
    window_s = float(report["model"]["window_s"])
    with (report_dir / PREDICTIONS_FILE).open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    # The windows' grid starts at the audio's first sample, 186 ms before the bag's start.
    first_sample_s = (truth.audio_t0_ns - truth.start_ns) / NS_PER_S
    assert float(rows[0]["t_start_s"]) == pytest.approx(first_sample_s, abs=1e-5)
    k = next(i for i, r in enumerate(rows) if r["truth"] == truth.label)
    assert k > 0 and rows[k - 1]["truth"] != truth.label
    a = float(rows[k]["t_start_s"])
    # Majority rule: window k is the first at least half inside the contact, so the contact
    # starts within one stride before the window's middle.
    assert a + window_s / 2 - STRIDE_S - FILE_DIGITS_S < contact["start_s"] \
        <= a + window_s / 2 + FILE_DIGITS_S, (a, contact["start_s"])
    assert abs(a + window_s / 2 - planted) <= STRIDE_S + TOLERANCE_S + HOP_S
    # The printed "Most confident errors": all errors are equally confident, so the first
    # listed is the contact's first window.
    listed = re.findall(rf"{re.escape(truth.path.name)}\s+(-?\d+\.\d+)-(-?\d+\.\d+)\s+"
                        rf"{truth.label}\s+ambient", printed)
    assert listed, printed
    assert float(listed[0][0]) == pytest.approx(a, abs=0.0051)
    # The trial's recording: its error log says "window a-b s" in the same seconds.
    texts = _rrd_texts(rrd_dir / "probe_leaf1.rrd", paths.MODEL_ERROR_EVENTS, "TextLog:text",
                       static=False)
    logged = sorted(float(m.group(1)) for t in texts
                    if (m := re.search(r"window (-?\d+\.\d+)-(-?\d+\.\d+) s", t)))
    assert len(logged) == sum(r["truth"] == truth.label for r in rows)
    assert logged[0] == pytest.approx(a, abs=0.0051)


def test_the_model_is_named_in_info_and_on_the_summary(
        evaluated: tuple[dict[str, Any], str, Path, Path]) -> None:
    _document, printed, report_dir, rrd_dir = evaluated
    report = json.loads((report_dir / REPORT_FILE).read_text(encoding="utf-8"))
    title = model_title(report["model"])
    assert title.startswith("always_ambient (features")
    [info] = _rrd_texts(rrd_dir / "probe_leaf1.rrd", paths.INFO, "TextDocument:text",
                        static=True)
    assert f"**model** {title}" in info
    [summary] = _rrd_texts(rrd_dir / "evaluation.rrd", paths.SUMMARY_REVIEW,
                           "TextDocument:text", static=True)
    assert summary.startswith(f"# Evaluation of {title}")
    assert printed.startswith(f"Model: {title}")

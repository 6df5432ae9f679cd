"""The layouts' structure (what a person reads off them), and tune's dB threshold lines.

Each layout is built as the commands build it (``blueprints.build``) and walked: the bag's
name (the info document) is in a view of its own in every layout; everything over the whole
bag (envelope, force, probabilities, lanes) sits in ONE column, so one instant lines up down
the screen, and the whole-bag mel (an image Rerun 0.41 letterboxes: its x is not that column's
time) sits in another; the envelope view is the dB one; the time panel shows the
``bag_seconds`` timeline. A real ``tune`` recording is read back for the dB lines: each is
``20 log10`` of its generation's linear threshold.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pytest
from command_bags import probe_spec
from rerun.chunk import RrdReader

import blueprints
from blueprints import paths
from contact_viewer.synthetic import write_bag

CLI = [str(Path(sys.executable).with_name("contact-viewer"))]
AUDIO_FLAGS = ["--audio-rate", "22050", "--audio-channels", "1", "--audio-format", "S16LE"]
WHOLE_BAG = {paths.AUDIO_ENVELOPE_DB_ROOT, paths.FORCE_ROOT, paths.MODEL_ROOT,
             paths.SEGMENTS_ROOT}
LAYOUT_CASES = [(name, model, tune) for name in blueprints.LAYOUTS for model in (False, True)
                for tune in (None, blueprints.TuneGenerations(3, 2))]


_views = blueprints.views


def _column_of(root: Any, origin: str) -> Any:
    """The top-level column (a child of the root container) holding a view of ``origin``."""
    for column in root.contents:
        if any(str(v.origin) == origin for v in _views(column)):
            return column
    raise AssertionError(f"no view of {origin}")


@pytest.mark.parametrize(("name", "model", "tune"), LAYOUT_CASES)
def test_each_layout_names_the_bag_and_keeps_the_whole_bag_in_one_column(
        name: str, model: bool, tune: blueprints.TuneGenerations | None) -> None:
    layout = blueprints.build(name, model=model, tune=tune)
    root = layout.root_container
    views = list(_views(root))
    origins = {str(v.origin) for v in views}
    assert paths.INFO in origins  # the bag's name, never in a hidden tab
    info_column = _column_of(root, paths.INFO)
    assert not any(type(c).__name__ == "Tabs" and any(str(v.origin) == paths.INFO
                                                      for v in _views(c))
                   for c in info_column.contents)
    expected = {paths.AUDIO_ENVELOPE_DB_ROOT, paths.SEGMENTS_ROOT}
    expected |= {paths.MODEL_ROOT} if model else set()
    expected |= {paths.FORCE_ROOT} if name == "default" else set()
    assert expected <= origins, origins
    columns = {id(_column_of(root, o)) for o in expected & WHOLE_BAG}
    assert len(columns) == 1, f"{name}: the whole-bag views are split over {len(columns)} columns"
    assert paths.MEL_FULL in origins
    assert id(_column_of(root, paths.MEL_FULL)) not in columns  # not under the plots
    # the first envelope view (the one in front) is in dB
    envelope = next(v for v in views if str(v.origin) in (paths.AUDIO_ENVELOPE_DB_ROOT,
                                                           paths.AUDIO_ENVELOPE_ROOT))
    assert str(envelope.origin) == paths.AUDIO_ENVELOPE_DB_ROOT


@pytest.mark.parametrize("name", list(blueprints.LAYOUTS))
def test_the_time_panel_shows_seconds_from_the_bags_start(name: str, tmp_path: Path) -> None:
    """Read back from the saved blueprint file (what ``rerun rec.rrd NAME.rbl`` loads)."""
    out = tmp_path / f"{name}.rbl"
    blueprints.build(name).save(paths.APP_ID, str(out))
    timelines = set()
    reader = RrdReader(out)
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch()
            if "TimePanelBlueprint:timeline" in batch.schema.names:
                timelines |= {str(v[0] if isinstance(v, list) else v)
                              for v in batch.column("TimePanelBlueprint:timeline").to_pylist()}
    assert timelines == {paths.SECONDS_TIMELINE}


def test_tune_logs_each_generations_thresholds_in_db(tmp_path: Path) -> None:
    truth = write_bag(tmp_path / "db_leaf1.bag", probe_spec("leaf"))
    rrd = tmp_path / "tune.rrd"
    proc = subprocess.run([*CLI, "tune", str(truth.path), *AUDIO_FLAGS, "--labels-dir",
                           str(tmp_path / "labels"), "--save", str(rrd)],
                          input="set alpha_offset 0.3\nquit\n", capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    values: dict[str, set[float]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names and paths.TIMELINE in batch.schema.names:
            flat = pa.array(batch.column("Scalars:scalars").to_pylist()).flatten()
            values.setdefault(str(chunk.entity_path), set()).update(flat.to_pylist())
    for generation in (0, 1):
        for threshold in paths.THRESHOLD_NAMES:
            (linear,) = values[paths.tune_threshold(generation, threshold)]
            (db,) = values[paths.tune_threshold_db(generation, threshold)]
            assert linear > 0 and db == pytest.approx(20 * np.log10(linear), abs=1e-9)
    # alpha moved both thresholds: the two generations' lines differ
    assert values[paths.tune_threshold_db(0, "T_contact")] != values[
        paths.tune_threshold_db(1, "T_contact")]

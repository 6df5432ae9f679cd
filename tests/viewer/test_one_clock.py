"""One clock: every entity with time is on the ``bag_seconds`` timeline (seconds from the bag's start),
and one instant reads the same seconds on that timeline, in the label file and in the events.

A bag written as a real recorder writes it (no AudioInfo, receive times at the ends of
4096-sample buffers; the bag's first message is a force sample, not audio sample 0), then the
real commands: ``contact-viewer segment`` writes the label file, ``contact-viewer BAG --save``
the recording, which is read back chunk by chunk.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from command_bags import TOLERANCE_S, assert_planted, probe_spec
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.synthetic import BagTruth, write_bag
from contact_viewer.units import NS_PER_S

CLI = [str(Path(sys.executable).with_name("contact-viewer"))]
AUDIO_FLAGS = ["--audio-rate", "22050", "--audio-channels", "1", "--audio-format", "S16LE"]


def _run(argv: list[str]) -> None:
    proc = subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def viewed(tmp_path_factory: pytest.TempPathFactory) -> tuple[BagTruth, dict[str, object], Path]:
    """(truth, the label file as JSON, the saved recording) of one probe bag."""
    out = tmp_path_factory.mktemp("clock")
    truth = write_bag(out / "clock_leaf1.bag", probe_spec("leaf"))
    # the audio's first sample is not the bag's first message: two zeros that could differ
    assert truth.audio_t0_ns != truth.start_ns
    _run(["segment", str(truth.path), *AUDIO_FLAGS])
    label_file = out / "clock_leaf1.contact.json"
    rrd = out / "clock.rrd"
    _run([str(truth.path), *AUDIO_FLAGS, "--save", str(rrd)])
    return truth, json.loads(label_file.read_text()), rrd


def _timed_batches(rrd: Path) -> list[tuple[str, pa.RecordBatch]]:
    """(entity, record batch) of every chunk that is not static."""
    out = []
    for chunk in RrdReader(rrd).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if paths.TIMELINE in names or paths.SECONDS_TIMELINE in names:
            out.append((str(chunk.entity_path), batch))
    return out


def _ns(column: pa.Array) -> np.ndarray:
    return np.asarray(column.cast(pa.int64()).to_numpy(zero_copy_only=False), np.int64)


def test_every_timed_entity_is_on_both_timelines_with_the_bags_start_as_zero(
        viewed: tuple[BagTruth, dict[str, object], Path]) -> None:
    truth, _, rrd = viewed
    batches = _timed_batches(rrd)
    entities = {entity for entity, _ in batches}
    timed = {p for p, _ in paths.LAYOUT} - {paths.MEL_FULL, paths.MEL_FULL_AXIS, paths.INFO,
                                            paths.AUDIO_DENOISED}  # static, or not logged here
    timed = {p for p in timed if not p.startswith(paths.CAMERA_ROOT)}
    assert timed | {paths.camera(truth.image_topic or "")} <= entities
    for entity, batch in batches:
        names = batch.schema.names
        assert paths.TIMELINE in names and paths.SECONDS_TIMELINE in names, (entity, names)
        bag_ns = _ns(batch.column(paths.TIMELINE))
        seconds_ns = _ns(batch.column(paths.SECONDS_TIMELINE))
        # the planted start (the bag's first message), not one read back from the recording
        np.testing.assert_array_equal(seconds_ns, bag_ns - truth.start_ns, err_msg=entity)


def test_a_contact_start_has_the_same_seconds_on_the_timeline_in_the_label_file_and_events(
        viewed: tuple[BagTruth, dict[str, object], Path]) -> None:
    truth, labels, rrd = viewed
    segments = labels["segments"]
    assert isinstance(segments, list)
    file_contacts = [(s["start_s"], s["end_s"]) for s in segments if s["contact"]]
    assert_planted(file_contacts, truth.contacts_s)  # the label file: planted seconds

    lane: list[tuple[float, str]] = []
    events: list[tuple[float, str]] = []
    for entity, batch in _timed_batches(rrd):
        seconds = _ns(batch.column(paths.SECONDS_TIMELINE)) / NS_PER_S
        if entity == paths.SEGMENTS_AUTO and "StateChange:state" in batch.schema.names:
            for t, v in zip(seconds, batch.column("StateChange:state").to_pylist(), strict=True):
                state = v[0] if isinstance(v, list) and v else v
                if state:
                    lane.append((float(t), str(state)))
        if entity == paths.SEGMENT_EVENTS:
            for t, v in zip(seconds, batch.column("TextLog:text").to_pylist(), strict=True):
                events.append((float(t), str(v[0] if isinstance(v, list) else v)))
    lane_starts = sorted(t for t, state in lane if state == truth.label)
    assert len(lane_starts) == len(file_contacts)
    for (start_s, _), on_timeline in zip(file_contacts, lane_starts, strict=True):
        assert abs(on_timeline - start_s) <= 1e-6  # the label file keeps microseconds
    for (planted, _), on_timeline in zip(truth.contacts_s, lane_starts, strict=True):
        assert abs(on_timeline - planted) <= TOLERANCE_S
    starts = [(t, text) for t, text in events if " start: contact " in text]
    assert len(starts) == len(file_contacts)
    for (start_s, _), (t, text) in zip(file_contacts, sorted(starts), strict=True):
        match = re.search(r"\[(\d+\.\d+) s,", text)
        assert match is not None, text
        assert abs(float(match.group(1)) - t) <= 0.0005 and abs(t - start_s) <= 1e-6, text

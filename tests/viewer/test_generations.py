"""What ``contact-viewer tune`` draws, read back from its recording: one generation per change.

A user's session runs through the real command line (``tune BAG --save OUT.rrd``, commands on
stdin: set, goto, split, step, undo). The recording and the layouts it sent are read back
(``rerun.chunk.RrdReader``), and the last layout's view contents are resolved over the
recording's entities with Rerun's entity-query rules (the most specific rule wins, then the
last one; see https://rerun.io/docs/reference/entity-queries). A real headless viewer then
opens the recording: the layout it made active is the last one sent, and a screenshot shows it.

Expectations come from the bag as planted (its audio start and length, its contacts), the
times the test edits at and the values it sets.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from viewer_harness import HeadlessViewer, looks_rendered, view_contents, vulkan_missing

from blueprints import paths
from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.labels.store import label_path, load_labels
from contact_viewer.segments.classes import lane_states
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag
from contact_viewer.units import NS_PER_S

_MISSING = vulkan_missing()
needs_viewer = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)

#: The user's session; every line but goto and quit makes a generation (0 is the opening).
COMMANDS = ("set alpha_offset 0.3", "goto 4", "split", "step beta_factor +1", "undo", "quit")
CURRENT, PREVIOUS = 4, 3  # generations after the undo: 1 set, 2 split, 3 step, 4 undo
SPLIT_S = 4.0
BETA, STEPPED_BETA = 0.5, 0.55  # the paper's beta_factor, and one step (0.05) up
TOLERANCE_S = 0.1
ROW_ID = "rerun.controls.RowId"


@dataclass
class Recording:
    """A tune recording read back."""

    #: Entity -> [(row id, bag time ns, component -> value)] of its temporal rows.
    rows: dict[str, list[tuple[bytes, int, dict[str, Any]]]] = field(default_factory=dict)
    #: Entity -> component -> value, logged static.
    static: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The layouts sent, in the order sent: blueprint entity -> component -> value.
    layouts: list[dict[str, dict[str, Any]]] = field(default_factory=list)


@dataclass
class View:
    name: str
    origin: str
    query: list[str]
    #: Entity -> component -> value of the visualizer overrides.
    overrides: dict[str, dict[str, Any]]


def read_recording(rrd: Path) -> Recording:
    reader = RrdReader(rrd)
    out = Recording()
    rows: dict[str, list[tuple[bytes, int, dict[str, Any]]]] = defaultdict(list)
    for chunk in reader.stream().to_chunks():
        batch = chunk.to_record_batch()
        entity = str(chunk.entity_path)
        components = [n for n in batch.schema.names if ":" in n]
        if chunk.is_static:
            out.static.setdefault(entity, {}).update(
                {n: batch.column(n).to_pylist()[-1] for n in components})
            continue
        if paths.TIMELINE not in batch.schema.names:
            continue
        ids = batch.column(ROW_ID).to_pylist()
        times = batch.column(paths.TIMELINE).cast(pa.int64()).to_pylist()
        values = {n: batch.column(n).to_pylist() for n in components}
        for i, (row_id, t) in enumerate(zip(ids, times, strict=True)):
            rows[entity].append((row_id, t, {n: v[i] for n, v in values.items()
                                             if v[i] is not None}))
    out.rows = dict(rows)
    sent = []
    for store in reader.blueprints():
        layout: dict[str, dict[str, Any]] = {}
        first = None
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch()
            ids = batch.column(ROW_ID).to_pylist()
            first = min([first, *ids]) if first is not None else min(ids)
            layout.setdefault(str(chunk.entity_path), {}).update(
                {n: batch.column(n).to_pylist()[-1] for n in batch.schema.names if ":" in n})
        sent.append((first, layout))
    out.layouts = [layout for _, layout in sorted(sent, key=lambda x: x[0])]
    return out


def views(layout: dict[str, dict[str, Any]]) -> dict[str, View]:
    """The views of a layout by name."""
    found: dict[str, View] = {}
    for entity, comps in layout.items():
        if "ViewBlueprint:display_name" not in comps:
            continue
        name = comps["ViewBlueprint:display_name"][0]
        query = layout.get(f"{entity}/ViewContents", {}).get("ViewContents:query", [])
        prefix = f"{entity}/ViewContents/overrides"
        overrides: dict[str, dict[str, Any]] = defaultdict(dict)
        for path, values in layout.items():
            if path.startswith(prefix + "/") and "/visualizers/" in path:
                target = path[len(prefix):].split("/visualizers/", 1)[0]
                overrides[target].update(values)
        found[name] = View(name, comps["ViewBlueprint:space_origin"][0], list(query),
                           dict(overrides))
    return found


def shown(view: View, entities: set[str]) -> set[str]:
    """The entities a view's contents take in (Rerun's entity-query rules)."""
    return view_contents(view.origin, view.query, entities)


def generation_entities(recording: Recording) -> set[str]:
    return {e for e in recording.rows if e.startswith((paths.TUNE_THRESHOLDS_ROOT + "/",
                                                       paths.TUNE_LANES_ROOT + "/"))}


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[BagTruth, Path, Path]:
    """(bag, recording, label file) of one user's tune session through the command line."""
    root = tmp_path_factory.mktemp("generations")
    truth = write_bag(root / "robot_leaf2.bag", BagSpec(
        embodiment="robot", samples_per_message=4096, audio_info=False,
        audio_latency_ns=3_000_000, width=64, height=48, fps=10.0, seed=2))
    rrd = root / "tune.rrd"
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_DATA_HOME", str(root / "xdg"))
        mp.delenv("DISPLAY", raising=False)
        mp.delenv("WAYLAND_DISPLAY", raising=False)
        mp.setattr("sys.stdin", io.StringIO("".join(f"{c}\n" for c in COMMANDS)))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["tune", str(truth.path), "--save", str(rrd), "--labels-dir",
                           str(root / "labels"), "--user", "ana"])
    assert status == 0, err.getvalue()
    assert "error:" not in out.getvalue(), out.getvalue()
    return truth, rrd, label_path(truth.path, root / "labels")


def test_each_generation_is_logged_once_at_the_true_times(
        session: tuple[BagTruth, Path, Path]) -> None:
    truth, rrd, _ = session
    recording = read_recording(rrd)
    assert generation_entities(recording) == {
        *(paths.tune_threshold(g, n) for g in range(CURRENT + 1) for n in paths.THRESHOLD_NAMES),
        *(paths.tune_lane(g) for g in range(CURRENT + 1))}
    audio_end_ns = truth.audio_t0_ns + truth.n_audio_samples * NS_PER_S // truth.sample_rate
    hop_ns = 128 * NS_PER_S // truth.sample_rate
    # The reader cannot know the transport latency: the audio's start is read that late.
    latency_ns = truth.spec.audio_latency_ns
    last_row: bytes | None = None
    spans = set()
    for g in range(CURRENT + 1):
        lines = [recording.rows[paths.tune_threshold(g, n)] for n in paths.THRESHOLD_NAMES]
        for rows in lines:
            # One value, at evenly spaced points (drawn dotted as the previous generation's)
            # from the audio's first sample to its end.
            times = [t for _, t, _ in rows]
            assert len(rows) >= 100 and 0 <= times[0] - truth.audio_t0_ns <= latency_ns
            assert audio_end_ns - 4 * hop_ns <= times[-1] <= audio_end_ns + latency_ns
            steps = {b - a for a, b in itertools.pairwise(times)}
            assert max(steps) - min(steps) <= 1 and max(steps) < NS_PER_S  # even, < 1 s apart
            assert len({tuple(r[2]["Scalars:scalars"]) for r in rows}) == 1
            spans.add(tuple(times))
        t_contact, t_non_contact = (rows[0][2]["Scalars:scalars"][0] for rows in lines)
        beta = STEPPED_BETA if g == PREVIOUS else BETA
        assert t_non_contact == pytest.approx(beta * t_contact)
        # Logged once: every row of generation g precedes every row of generation g + 1.
        ids = [r[0] for rows in [*lines, recording.rows[paths.tune_lane(g)]] for r in rows]
        assert last_row is None or min(ids) > last_row, f"generation {g} logged again later"
        last_row = max(ids)
    assert len(spans) == 1, f"generations at shifted times: {sorted(spans)}"


def test_the_last_layout_shows_one_current_generation_and_the_previous_one(
        session: tuple[BagTruth, Path, Path]) -> None:
    truth, rrd, labels = session
    recording = read_recording(rrd)
    assert len(recording.layouts) >= CURRENT + 1  # one layout a change, and the opening's
    by_name = views(recording.layouts[-1])
    entities = set(recording.rows) | set(recording.static)
    generations = generation_entities(recording)

    envelope = _linear_envelope(by_name)
    lines = shown(envelope, entities)
    # The undo took back a beta step: T_non-contact moved back, T_contact did not, so only
    # the previous T_non-contact is drawn (and named in the legend) beside the current pair.
    previous = {paths.tune_threshold(PREVIOUS, "T_non_contact")}
    assert lines & generations == {paths.tune_threshold(CURRENT, n)
                                   for n in paths.THRESHOLD_NAMES} | previous
    assert paths.AUDIO_ENVELOPE in lines  # E(t) stays
    assert not lines & {paths.AUDIO_T_CONTACT, paths.AUDIO_T_NON_CONTACT}  # log_bag's: hidden
    assert set(envelope.overrides) == previous
    assert all("(previous)" in o["SeriesPoints:names"][0] for o in envelope.overrides.values())
    current_pair = {e for e in lines & generations if e not in envelope.overrides}
    assert current_pair == {paths.tune_threshold(CURRENT, n) for n in paths.THRESHOLD_NAMES}

    lanes = {name: shown(v, entities) & generations for name, v in by_name.items()
             if v.origin == paths.SEGMENTS_ROOT}
    assert lanes == {f"intervals: generation {CURRENT}": {paths.tune_lane(CURRENT)},
                     f"previous: generation {PREVIOUS}": {paths.tune_lane(PREVIOUS)}}
    dimmed = by_name[f"previous: generation {PREVIOUS}"].overrides[paths.tune_lane(PREVIOUS)]
    # (the view's name says "previous"; the labels are the lane's own, so they fit its bars)
    assert dimmed["StateConfiguration:labels"] == lane_states()[1]
    assert not any(paths.SEGMENTS_AUTO in shown(v, entities) for v in by_name.values())

    # The current lane is the label file on disk: the split at 4.0 s kept (the undo took back
    # the beta step), the planted contacts found.
    doc = load_labels(labels, expected_fingerprint=fingerprint(truth.path).to_dict())
    assert doc is not None and doc.params["beta_factor"] == BETA
    lane = [(t, r.get("StateChange:state", [None])[0])
            for _, t, r in recording.rows[paths.tune_lane(CURRENT)]]
    # a manual interval's state is marked: "leaf (manual)"
    starts = {truth.start_ns + round(s.start_s * NS_PER_S):
              s.label + (" (manual)" if s.source == "manual" else "") for s in doc.segments}
    assert {t: state for t, state in lane if state} == starts
    assert starts[truth.start_ns + round(SPLIT_S * NS_PER_S)] == "leaf (manual)"
    # The events list shows the current generation's intervals (the split's two halves
    # included), not the opening's.
    events = by_name[f"events: generation {CURRENT}"]
    every = {paths.SEGMENT_EVENTS} | {paths.tune_events(g) for g in range(CURRENT + 1)}
    assert shown(events, entities) & every == {paths.tune_events(CURRENT)}
    logged = recording.rows[paths.tune_events(CURRENT)]
    assert len(logged) == 2 * len(doc.segments)
    assert {t for _, t, _ in logged} == {truth.start_ns + round(t * NS_PER_S) for s in doc.segments
                                         for t in (s.start_s, s.end_s)}
    assert truth.start_ns + round(SPLIT_S * NS_PER_S) in {t for _, t, _ in logged}
    for start, end in truth.contacts_s:
        inside = [s for s in doc.segments if s.contact and start - TOLERANCE_S < s.start_s
                  and s.end_s < end + TOLERANCE_S]
        assert abs(inside[0].start_s - start) < TOLERANCE_S
        assert abs(inside[-1].end_s - end) < TOLERANCE_S


def test_stale_previous_thresholds_leave_the_view_and_its_legend(
        session: tuple[BagTruth, Path, Path]) -> None:
    """The previous generation's threshold lines are shown only where they differ from the
    current ones; its lane stays in the ``previous`` view whatever changed."""
    _, rrd, _ = session
    recording = read_recording(rrd)
    entities = set(recording.rows) | set(recording.static)
    generations = generation_entities(recording)
    by_current = {}
    for layout in recording.layouts:
        for name in views(layout):
            if name.startswith("intervals: generation "):
                by_current[int(name.rsplit(" ", 1)[1])] = views(layout)
    both = paths.THRESHOLD_NAMES
    # 1: alpha set (both thresholds moved); 2: the split (an edit: neither moved);
    # 3: beta stepped (T_non-contact moved); 4: the step undone (T_non-contact moved back).
    expected_previous = {1: both, 2: (), 3: ("T_non_contact",), 4: ("T_non_contact",)}
    for current, names in expected_previous.items():
        layout = by_current[current]
        envelope = _linear_envelope(layout)
        lines = shown(envelope, entities) & generations
        previous = {paths.tune_threshold(current - 1, n) for n in names}
        assert lines == {paths.tune_threshold(current, n) for n in both} | previous, current
        assert set(envelope.overrides) == previous, current  # the legend's "(previous)"
        lane_view = layout[f"previous: generation {current - 1}"]
        assert shown(lane_view, entities) & generations == {paths.tune_lane(current - 1)}
    # At open, before any change, the previous view shows the opening's lane too (no change
    # yet) instead of an empty view, and no previous threshold is drawn.
    opening = by_current[0]
    assert shown(opening["previous: generation 0"], entities) & generations == {
        paths.tune_lane(0)}
    assert not _linear_envelope(opening).overrides


def _linear_envelope(layout: dict[str, View]) -> View:
    """The linear envelope view of a tune layout (its name also names the series)."""
    return next(v for name, v in layout.items() if name.startswith("envelope (linear)"))


@needs_viewer
def test_the_viewer_shows_the_last_layout(session: tuple[BagTruth, Path, Path],
                                          tmp_path: Path) -> None:
    _, rrd, _ = session
    with HeadlessViewer([rrd]) as viewer:
        loaded = viewer.wait_loaded()
        assert loaded.view_reports == []
        names = {name for _, name in loaded.views}
        assert {f"intervals: generation {CURRENT}", f"previous: generation {PREVIOUS}"} <= names
        active = viewer.client.get_blueprint().blueprint
        queries = [v["ViewContents"]["query"] for v in active.values() if "ViewContents" in v]
        assert any(f"+ {paths.tune_generation(CURRENT)}/**" in q for q in queries)
        viewer.pause_at(loaded, paths.TIMELINE, SPLIT_S + 0.5)
        png = viewer.screenshot(tmp_path / "tune.png")
    ok, why = looks_rendered(png)
    assert ok, why

"""The dataset page's server in this process, called as the page calls it (no browser): the
table, opening a bag (its lock taken, the previous bag's released, the editing page's
state switched to it), marking reviewed (closing the open bag first), a bad request, and a
bag opened from an evaluation folder with the trial's prediction and error lanes."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from constant_model import constant_features_model
from dataset_bags import write_dataset

from blueprints import paths
from contact_viewer.annotate.evaluation import read_evaluation
from contact_viewer.commands.annotate import AnnotateSettings
from contact_viewer.commands.annotate_dataset import DatasetRun, evaluation_folder, open_dataset
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.settings import BagSettings
from contact_viewer.session.edit_lock import lock_holder


def _call(run: DatasetRun, what: str, body: dict[str, Any] | None = None
          ) -> tuple[int, Any]:
    url = f"http://127.0.0.1:{run.server.port}/{run.server.token}/{what}"
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=30) as r:
            raw = r.read()
            return r.status, json.loads(raw) if r.headers["Content-Type"] == "application/json" \
                else raw.decode()
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


@pytest.fixture
def served(tmp_path_factory: pytest.TempPathFactory, tmp_path: Path) -> Iterator[DatasetRun]:
    bags = write_dataset(tmp_path_factory.mktemp("ds") / "bags", 4)
    labels = tmp_path / "labels"
    segment_bags(bags[:3], SegmentSettings(session=BagSettings(labels_dir=labels)))
    settings = AnnotateSettings(bags=BagSettings(labels_dir=labels), user="ana")
    with open_dataset([bags[0].parent], settings) as run:
        yield run


def _ready(run: DatasetRun, name: str) -> dict[str, Any]:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        _, state = _call(run, "api/state?page=p1")
        if state["phase"] != "loading" and state["bag_name"] == name:
            return dict(state)
        time.sleep(0.1)
    raise AssertionError(f"{name} never became ready: {state}")


def test_open_switches_the_editing_page_and_the_locks(served: DatasetRun) -> None:
    url = f"http://127.0.0.1:{served.server.port}/dataset/api/table"
    with pytest.raises(urllib.error.HTTPError, match="403"):
        urllib.request.urlopen(url, timeout=30)  # no token
    url = f"http://127.0.0.1:{served.server.port}/?token={served.server.token}"
    with urllib.request.urlopen(url, timeout=30) as r:
        assert "dataset.js" in r.read().decode()
    code, table = _call(served, "dataset/api/table")
    rows = table["rows"]
    assert code == 200 and sorted(r["state"] for r in rows) == ["automatic"] * 3 + ["none"]
    assert table["current"] is None and "review first" in table["review_rule"]
    fresh = next(r["index"] for r in rows if r["state"] == "none")
    done = next(r["index"] for r in rows if r["state"] != "none")

    code, answer = _call(served, "dataset/api/open", {"index": done})
    assert code == 200 and answer["ok"], answer
    state = _ready(served, rows[done]["name"])
    assert state["phase"] == "ready" and state["read_only"] is None
    first_label = Path(rows[done]["label_path"])
    assert lock_holder(first_label) is not None
    code, html = _call(served, "bag")
    assert code == 200 and "bag_bar.js" in html and "page.js" in html

    # The next bag (no label file yet): the first one's lock released, the new one's taken
    # and its label file made when it is read.
    code, answer = _call(served, "dataset/api/open", {"index": fresh})
    assert code == 200 and answer["ok"]
    _ready(served, rows[fresh]["name"])
    assert lock_holder(first_label) is None
    assert lock_holder(Path(rows[fresh]["label_path"])) is not None
    deadline = time.monotonic() + 10  # its row is read again once the bag is
    while time.monotonic() < deadline:
        code, table = _call(served, "dataset/api/table")
        if table["rows"][fresh]["state"] != "none":
            break
        time.sleep(0.1)
    assert table["current"] == fresh
    assert table["rows"][fresh]["state"] == "automatic" and table["rows"][fresh]["contacts"] >= 1

    # Reviewed: the open bag is closed first (its session would save over the mark).
    code, answer = _call(served, "dataset/api/review", {"index": fresh})
    assert code == 200 and answer["row"]["reviewed_by"] == "ana", answer
    assert lock_holder(Path(rows[fresh]["label_path"])) is None
    written = json.loads(Path(rows[fresh]["label_path"]).read_text(encoding="utf-8"))
    assert written["review"]["user"] == "ana"
    assert _call(served, "dataset/api/table")[1]["current"] is None


def test_bad_requests_are_refused_with_a_message(served: DatasetRun) -> None:
    code, answer = _call(served, "dataset/api/open", {"index": 99})
    assert code == 400 and "no bag 99" in answer["message"]
    code, answer = _call(served, "dataset/api/open", {"index": "0"})
    assert code == 400 and "integer" in answer["message"]
    code, answer = _call(served, "dataset/api/preview", {})
    assert code == 400 and "open the bag" in answer["message"]
    code, answer = _call(served, "dataset/api/apply", {})
    assert code == 400 and "preview first" in answer["message"]
    code, answer = _call(served, "dataset/api/nothing", {})
    assert code == 404


class Rrd:
    """A recording's rows per entity, read back from its .rrd (``rerun.chunk``)."""

    def __init__(self, path: Path) -> None:
        from rerun.chunk import RrdReader

        self.store = RrdReader(path).stream().collect()
        self.entities = set(self.store.schema().entity_paths())

    def series(self, entity: str, component: str) -> tuple[list[int], list[Any]]:
        import pyarrow as pa
        import pyarrow.compute as pc

        table = self.store.reader(index=paths.SECONDS_TIMELINE, contents=entity).to_arrow_table()
        name = f"{entity}:{component}"
        table = table.filter(pc.is_valid(table[name])).sort_by(paths.SECONDS_TIMELINE)
        times = table[paths.SECONDS_TIMELINE].cast(pa.int64()).to_pylist()
        return times, [v[0] if isinstance(v, list) and len(v) == 1 else v
                       for v in table[name].to_pylist()]


@pytest.mark.parametrize("given", ["evaluation", "model"])
def test_a_bag_opened_from_an_evaluation_carries_its_prediction_and_error_lanes(
        tmp_path_factory: pytest.TempPathFactory, tmp_path: Path, given: str) -> None:
    """The trial's windows of predictions.csv logged into the bag's recording as the viewer's
    prediction, error and probability lanes (no model runs): read back from the recording's
    copy on disk, the error events at the wrong windows' centres; a bag the evaluation did
    not score gets none. With ``model`` (``annotate DIR --model``) the page evaluates the
    model on every bag first, into a folder beside the labels."""
    bags = write_dataset(tmp_path_factory.mktemp("ds") / "bags", 3)
    labels, copies = tmp_path / "labels", tmp_path / "rrd"
    copies.mkdir()
    session = BagSettings(labels_dir=labels)
    segment_bags(bags, SegmentSettings(session=session))
    model = constant_features_model(tmp_path / "always_ambient", "ambient")
    settings = AnnotateSettings(bags=session, user="ana", copy_dir=copies)
    if given == "evaluation":
        evaluate(bags[:2], EvaluateSettings(model=model, session=session, out=tmp_path / "ev",
                                            viewer=False, cache=False))
        opened = open_dataset([bags[0].parent], settings, evaluation=tmp_path / "ev")
    else:
        opened = open_dataset([bags[0].parent], settings, model=model)
    with opened as run:
        assert run.evaluation is not None
        folder = run.evaluation.folder
        code, listed = _call(run, "dataset/api/errors")
        assert code == 200 and listed["errors"] and listed["folder"] == str(folder)
        strips = {}
        for bag in (bags[0], bags[2]):
            index = run.bags.index(bag)
            assert _call(run, "dataset/api/open", {"index": index})[0] == 200
            _ready(run, bag.name)
            code, strips[bag] = _call(run, "api/strip")  # the page's editing strip
            assert code == 200
            run.close_bag()  # the recording flushed and closed
    if given == "model":
        assert folder == evaluation_folder(labels, model) and folder.parent.parent == labels
    evaluation = read_evaluation(folder)
    wrong = [e for e in evaluation.errors if e.bag == bags[0].name]
    assert wrong, "the constant model gets every contact window of the bag wrong"

    rrd = Rrd(copies / f"{bags[0].name}.rrd")
    _, predicted = rrd.series(paths.MODEL_PREDICTION, "StateChange:state")
    assert {s for s in predicted if s} == {"ambient"}  # ("" ends a state)
    _, lane = rrd.series(paths.MODEL_ERROR_LANE, "StateChange:state")
    assert {s for s in lane if s} == {f"{e.truth} -> ambient" for e in wrong}
    times, texts = rrd.series(paths.MODEL_ERROR_EVENTS, "TextLog:text")
    assert len(texts) == len(wrong) and all("-> ambient (confidence" in t for t in texts)
    # At each wrong window's centre, seconds from the bag's first message (1 ms: the CSV's
    # rounding).
    centres = sorted((e.start_s + e.end_s) / 2 for e in wrong)
    assert np.allclose(np.array(times) / 1e9, centres, atol=1e-3)
    assert paths.strip_lane(paths.MODEL_ERROR_LANE) in rrd.entities
    # The page's strip has the same two lanes, as [start_s, end_s, state].
    lanes = strips[bags[0]]["model"]
    assert {s for _, _, s in lanes["prediction"]} == {"ambient"}
    assert {s for _, _, s in lanes["errors"]} == {f"{e.truth} -> ambient" for e in wrong}
    assert all(a < b for a, b, _ in lanes["errors"])
    assert (strips[bags[2]]["model"] is not None) == (given == "model")
    assert paths.model_probability("ambient") in rrd.entities
    other = Rrd(copies / f"{bags[2].name}.rrd")
    assert paths.SEGMENTS_AUTO in other.entities
    model_lanes = {e for e in other.entities if e.startswith(paths.MODEL_ROOT)}
    assert bool(model_lanes) == (given == "model")  # scored only when the page evaluated it

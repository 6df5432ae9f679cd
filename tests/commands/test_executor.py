"""``commands.executor``: per-bag work on a Dask cluster of 2 workers on 127.0.0.1 gives what
the local run gives (label files, dataset files, evaluation), the cluster listens on the
loopback only, results come back in order, and Ctrl-C stops the cluster a run started."""

from __future__ import annotations

import json
import math
import re
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest
from command_bags import assert_planted, probe_spec
from interrupted_batch import interrupt_segment

from contact_viewer.cli import main
from contact_viewer.commands.dataset import DatasetCommandSettings, export_dataset
from contact_viewer.commands.evaluate import EvaluateSettings, evaluate
from contact_viewer.commands.executor import ExecutorSettings, map_bags, start_local_cluster
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.train import TrainSettings, train
from contact_viewer.errors import ConfigError
from contact_viewer.labels.store import label_path
from contact_viewer.model.report import PREDICTIONS_FILE, REPORT_FILE
from contact_viewer.synthetic import BagTruth, write_bag

pytest.importorskip("distributed")

CLASSES3 = ("leaf", "twig", "trunk")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """One local cluster of 2 workers for the module (started as ``--executor dask`` does)."""
    local = start_local_cluster(2)
    try:
        yield local
    finally:
        local.close()


@pytest.fixture(scope="module")
def dask(cluster: Any) -> ExecutorSettings:
    return ExecutorSettings(kind="dask", scheduler=cluster.scheduler_address)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> list[BagTruth]:
    """One recorder-style probe bag per class (4096-sample buffers, no AudioInfo)."""
    root = tmp_path_factory.mktemp("bags")
    return [write_bag(root / f"probe_{label}1.bag", probe_spec(label, seed=i + 1))
            for i, label in enumerate(CLASSES3)]


def _copy(bags: list[BagTruth], folder: Path) -> Path:
    folder.mkdir(parents=True)
    for truth in bags:
        shutil.copy(truth.path, folder / truth.path.name)
    return folder


def _without_times(text: str) -> str:
    """A label file's text with its times and users blanked (they differ run to run)."""
    return re.sub(r'"(created_at|updated_at|time|user)": "[^"]*"', r'"\1": "-"', text)


def _listening(pids: list[int]) -> list[tuple[int, str, int]]:
    found = []
    for pid in pids:
        for conn in psutil.Process(pid).net_connections(kind="inet"):
            if conn.status == psutil.CONN_LISTEN:
                found.append((pid, conn.laddr.ip, conn.laddr.port))
    return found


def test_the_local_cluster_has_two_workers_and_listens_on_loopback_only(cluster: Any) -> None:
    workers = cluster.scheduler_info["workers"]
    assert len(workers) == 2
    assert all(addr.startswith("tcp://127.0.0.1:") for addr in workers)
    me = psutil.Process()
    pids = [me.pid, *(c.pid for c in me.children(recursive=True))]
    sockets = _listening(pids)
    scheduler_port = int(cluster.scheduler_address.rsplit(":", 1)[1])
    assert scheduler_port in {port for _pid, _ip, port in sockets}
    assert len({pid for pid, _ip, _port in sockets}) >= 3, "scheduler and two worker processes"
    assert [s for s in sockets if s[1] != "127.0.0.1"] == []


@pytest.mark.parametrize("where", ["local", "pool", "dask"])
def test_results_come_back_in_the_items_order_with_failures_turned_into_results(
        where: str, dask: ExecutorSettings) -> None:
    settings = {"local": ExecutorSettings(), "pool": ExecutorSettings(workers=2),
                "dask": dask}[where]
    items = [16.0, -1.0, 9.0, 4.0, 0.25]
    seen: list[int] = []
    out = map_bags(math.sqrt, items, settings, on_result=lambda i, _r: seen.append(i),
                   on_error=lambda x, err: -1.0 if isinstance(err, ValueError) else 0.0)
    assert out == [4.0, -1.0, 3.0, 2.0, 0.5]
    assert sorted(seen) == list(range(len(items)))
    with pytest.raises(ValueError, match="math domain error"):
        map_bags(math.sqrt, items, settings)


def test_settings_refuse_what_cannot_run() -> None:
    with pytest.raises(ConfigError, match="--scheduler tcp://h:1 needs --executor dask"):
        ExecutorSettings(kind="local", scheduler="tcp://h:1")
    with pytest.raises(ConfigError, match="tcp://HOST:PORT"):
        ExecutorSettings(kind="dask", scheduler="127.0.0.1")
    with pytest.raises(ConfigError, match="--workers -1"):
        ExecutorSettings(workers=-1)
    with pytest.raises(ConfigError, match="--no-viewer"):
        EvaluateSettings(model=Path("m"), executor=ExecutorSettings(kind="dask"))


def test_segment_on_the_cluster_writes_the_label_files_the_local_run_writes(
        bags: list[BagTruth], dask: ExecutorSettings, tmp_path: Path) -> None:
    here = segment_bags([_copy(bags, tmp_path / "here")], SegmentSettings())
    there = segment_bags([_copy(bags, tmp_path / "there")], SegmentSettings(executor=dask))
    assert [r.bag.name for r in there.results] == [r.bag.name for r in here.results]
    assert [r.status for r in there.results] == ["new"] * 3
    for a, b, truth in zip(here.results, there.results,
                           sorted(bags, key=lambda t: t.path.name), strict=True):
        assert_planted([(s.start_s, s.end_s) for s in b.segments if s.contact])
        assert {s.label for s in b.segments if s.contact} == {truth.label}
        text_a = label_path(a.bag).read_text(encoding="utf-8")
        text_b = label_path(b.bag).read_text(encoding="utf-8")
        assert _without_times(text_b) == _without_times(text_a)
        assert a.force == b.force


def test_segment_command_line_runs_on_a_scheduler(
        bags: list[BagTruth], cluster: Any, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    folder = _copy(bags, tmp_path / "data")
    code = main(["segment", str(folder), "--executor", "dask", "--scheduler",
                 cluster.scheduler_address, "--json"])
    out, _err = capsys.readouterr()
    assert code == 0
    docs = json.loads(out)
    assert sorted(Path(d["bag"]).name for d in docs) == sorted(t.path.name for t in bags)
    assert all(label_path(folder / t.path.name).is_file() for t in bags)
    code = main(["segment", str(folder), "--scheduler", "tcp://127.0.0.1:1"])
    _out, err = capsys.readouterr()
    assert code == 2 and "needs --executor dask" in err and "Traceback" not in err


def test_dataset_on_the_cluster_writes_the_files_the_local_run_writes(
        bags: list[BagTruth], dask: ExecutorSettings, tmp_path: Path) -> None:
    folder = _copy(bags, tmp_path / "data")
    here = export_dataset([folder], DatasetCommandSettings(out=tmp_path / "here"))
    there = export_dataset([folder], DatasetCommandSettings(out=tmp_path / "there",
                                                            executor=dask))
    assert here.manifest is not None and there.manifest is not None
    assert there.manifest.read_bytes() == here.manifest.read_bytes()
    assert {r.category for r in there.rows} == {*CLASSES3, "ambient"}
    files = sorted(p.relative_to(tmp_path / "here") for p in (tmp_path / "here").rglob("*")
                   if p.is_file())
    assert len(files) == 1 + 2 * len(there.rows)  # the manifest, a WAV and a JPEG a window
    for rel in files:
        assert (tmp_path / "there" / rel).read_bytes() == (tmp_path / "here" / rel).read_bytes()


def _assert_same_predictions(there: bytes, here: bytes) -> None:
    """Two predictions.csv files: the same rows, bags, windows, truths and predicted classes;
    probabilities within 1e-5 (a Dask worker runs numpy's BLAS on one thread, this process
    on several: sums in another order can move the 6th decimal)."""
    rows_a = [line.split(",") for line in there.decode().splitlines()]
    rows_b = [line.split(",") for line in here.decode().splitlines()]
    assert len(rows_a) == len(rows_b) > 1
    assert rows_a[0] == rows_b[0]
    for a, b in zip(rows_a[1:], rows_b[1:], strict=True):
        assert a[:5] == b[:5], (a, b)  # bag, t_start_s, t_end_s, truth, prediction
        assert all(abs(float(x) - float(y)) <= 1e-5 for x, y in zip(a[5:], b[5:], strict=True))


def test_evaluate_on_the_cluster_scores_what_the_local_run_scores_and_shares_the_cache(
        bags: list[BagTruth], dask: ExecutorSettings, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    root = tmp_path / "train"
    root.mkdir()
    for n in (2, 3):
        for i, label in enumerate(CLASSES3):
            write_bag(root / f"probe_{label}{n}.bag", probe_spec(label, seed=10 * n + i))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "train-cache"))
    model = train([root], TrainSettings(kind="features", out=tmp_path / "model", val=0.3,
                                        epochs=20, seed=0)).out_dir
    test_bags = [t.path for t in bags]
    runs = {}
    for name, executor in (("here", None), ("there", dask)):
        monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / f"cache-{name}"))
        runs[name] = evaluate(test_bags, EvaluateSettings(
            model=model, out=tmp_path / name, viewer=False, executor=executor))
    here, there = runs["here"].report, runs["there"].report
    assert here is not None and there is not None
    _assert_same_predictions((tmp_path / "there" / PREDICTIONS_FILE).read_bytes(),
                             (tmp_path / "here" / PREDICTIONS_FILE).read_bytes())
    assert [str(r.bag) for r in there.results] == [str(t.path) for t in bags]
    for name in ("here", "there"):
        report = json.loads((tmp_path / name / REPORT_FILE).read_text())
        assert [Path(t["bag"]).name for t in report["trials"]] == \
            [t.path.name for t in bags], "one trial per bag, in the bags' order"
    a = json.loads((tmp_path / "here" / REPORT_FILE).read_text())
    b = json.loads((tmp_path / "there" / REPORT_FILE).read_text())
    assert b["metrics"] == a["metrics"]
    # Content-addressed: the workers wrote the entries the local run wrote, same names.
    names = {p.relative_to(tmp_path / "cache-here")
             for p in (tmp_path / "cache-here").rglob("*.safetensors")}
    assert names and names == {p.relative_to(tmp_path / "cache-there")
                               for p in (tmp_path / "cache-there").rglob("*.safetensors")}
    # A model retrained into the same folder: the cluster's workers (they keep the model
    # they loaded) predict with the new one, as the local run does.
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "train-cache"))
    train([root], TrainSettings(kind="features", out=model, val=0.3, epochs=3, seed=5))
    again = {}
    for name, executor in (("here2", None), ("there2", dask)):
        evaluate(test_bags, EvaluateSettings(model=model, out=tmp_path / name, viewer=False,
                                             cache=False, executor=executor))
        again[name] = (tmp_path / name / PREDICTIONS_FILE).read_bytes()
    _assert_same_predictions(again["there2"], again["here2"])
    assert again["here2"] != (tmp_path / "here" / PREDICTIONS_FILE).read_bytes(), \
        "the retrained model predicts otherwise"


def _cmdline(proc: psutil.Process) -> list[str]:
    try:
        return proc.cmdline()
    except psutil.Error:  # gone meanwhile
        return []


def test_ctrl_c_cancels_the_rest_and_closes_the_cluster_it_started(
        bags: list[BagTruth], tmp_path: Path) -> None:
    folder = _copy(bags, tmp_path / "data")
    me = psutil.Process()
    before = {c.pid for c in me.children(recursive=True)}
    seen: list[int] = []

    def stop(i: int, _result: object) -> None:
        seen.append(i)
        raise KeyboardInterrupt

    from contact_viewer.commands.segment import run_jobs
    from contact_viewer.commands.segment_batch import SegmentJob
    from contact_viewer.session.analysis import AnalysisSettings

    jobs = [SegmentJob(bag=folder / t.path.name, settings=AnalysisSettings())
            for t in bags]
    with pytest.raises(KeyboardInterrupt):
        run_jobs(jobs, 2, stop, ExecutorSettings(kind="dask", workers=2))
    assert len(seen) == 1
    # multiprocessing's resource tracker serves this pytest process for its whole life; it
    # starts with the first cluster of the process (this test when run alone) and is no
    # worker of the cluster.
    started = {c.pid for c in me.children(recursive=True)
               if "multiprocessing.resource_tracker" not in " ".join(_cmdline(c))} - before
    alive = psutil.wait_procs([psutil.Process(p) for p in started if psutil.pid_exists(p)],
                             timeout=10)[1]
    assert alive == [], "the cluster's worker processes are stopped"
    # Every label file on disk is a whole document (written atomically, or not at all).
    for t in bags:
        path = label_path(folder / t.path.name)
        if path.exists():
            assert json.loads(path.read_text(encoding="utf-8"))["segments"]


def test_ctrl_c_on_the_command_line_stops_the_cluster_and_leaves_whole_label_files(
        tmp_path: Path) -> None:
    source = write_bag(tmp_path / "probe_leaf1.bag", probe_spec("leaf", seed=1))
    n = 120
    run = interrupt_segment(source.path, tmp_path / "many", n, "--executor", "dask",
                            "--workers", "2")
    assert len(run.workers) >= 2, "the local cluster's worker processes"
    assert run.code == 130, run.log
    assert "interrupted" in run.log and "Traceback" not in run.log
    alive = psutil.wait_procs(run.workers, timeout=15)[1]
    assert alive == [], "the cluster the command started is closed"
    run.check_label_files(n)


_STOPPED_CLOSE = """
import logging
from contact_viewer import stopping
from contact_viewer.commands import executor
cluster = executor.start_local_cluster(1)
stopping._received = 2  # as after Ctrl-C
executor._close_cluster(cluster)
try:
    raise ConnectionError("the comm was closed")
except ConnectionError:
    logging.getLogger("distributed.batched").info("Batched Comm Closed", exc_info=True)
    logging.getLogger("distributed.core").error("Error in batched write", exc_info=True)
"""


def test_what_a_stopped_clusters_close_logs_is_not_shown() -> None:
    """After a stop signal the workers are killed and the cluster closed; Dask's records of
    the broken connections (INFO "Batched Comm Closed" with a traceback, once in CI: the
    cluster's close restores its handlers' level, INFO) are kept off the terminal. In a
    process of its own, as the command line's."""
    import subprocess
    import sys

    pytest.importorskip("distributed")
    done = subprocess.run([sys.executable, "-c", _STOPPED_CLOSE], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "Batched Comm Closed" not in done.stderr, \
        done.stderr

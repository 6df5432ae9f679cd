"""``contact-viewer tune``: driven as a user would, through stdin, with a real headless viewer.

The viewer tests need a Vulkan driver (Mesa's lavapipe: Debian ``mesa-vulkan-drivers``); they
skip without one unless ``CONTACT_VIEWER_REQUIRE_VIEWER=1`` (as in CI). The ``--save`` tests
(no viewer) always run.
"""

from __future__ import annotations

import contextlib
import json
import os
import pty
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from datetime import datetime
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from child_env import headless_env
from lock_holder import lock_held_elsewhere
from viewer_harness import HeadlessViewer, vulkan_missing

from blueprints import paths
from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.cli import main
from contact_viewer.cli.tune_commands import TuneCommands
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.tune import TuneSettings, TuneViewer, open_tune
from contact_viewer.errors import LabelFileError
from contact_viewer.labels.schema import SCHEMA_VERSION, LabelFile
from contact_viewer.labels.store import backup_path, label_path, load_labels
from contact_viewer.session.settings import SessionSettings
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer.tune import open_live_tune

_MISSING = vulkan_missing()
needs_viewer = pytest.mark.skipif(
    _MISSING is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot render: {_MISSING}",
)

USER = "ana"


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A 15 s leaf bag, contacts at 3-5.5 s and 9-11.5 s. Every test keeps its label file in
    its own --labels-dir (looked in first), so none goes beside the shared bag."""
    folder = tmp_path_factory.mktemp("tune_bag")
    return write_bag(folder / "synthetic_leaf1.bag", BagSpec(width=160, height=120, fps=10.0))


@pytest.fixture
def env(tmp_path: Path) -> dict[str, str]:
    """No display, and a private default labels folder."""
    return headless_env(tmp_path / "xdg-data")


class Tune:
    """``contact-viewer tune`` as a subprocess with stdout piped and stdin piped (or a TTY)."""

    def __init__(self, args: list[str], env: dict[str, str], stdin: int | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "contact_viewer.cli", "tune", *args],
            stdin=subprocess.PIPE if stdin is None else stdin, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True, env=env, bufsize=1)
        self.lines: queue.Queue[str | None] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def next_line(self, timeout_s: float = 30.0) -> str:
        try:
            line = self.lines.get(timeout=timeout_s)
        except queue.Empty:
            raise AssertionError(f"no output in {timeout_s} s; so far:\n" + "\n".join(self.seen)
                                 ) from None
        if line is None:
            err = self.proc.stderr.read() if self.proc.stderr else ""
            raise AssertionError("tune exited; output:\n" + "\n".join(self.seen) + "\n" + err)
        self.seen.append(line)
        return line

    def wait_for(self, prefix: str, timeout_s: float = 60.0) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            line = self.next_line(max(0.1, deadline - time.monotonic()))
            if line.startswith(prefix):
                return line

    def send(self, command: str) -> str:
        """Send one command; return the first line of its message."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        self.wait_for(f"> {command}")
        return self.next_line()

    def finish(self, timeout_s: float = 30.0) -> int:
        with contextlib.suppress(BrokenPipeError, OSError):
            if self.proc.stdin:
                self.proc.stdin.close()
        return self.proc.wait(timeout=timeout_s)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


@contextlib.contextmanager
def tune(args: list[str], env: dict[str, str], stdin: int | None = None) -> Iterator[Tune]:
    t = Tune(args, env, stdin)
    try:
        yield t
    finally:
        t.kill()


def load(path: Path, bag: Path) -> LabelFile:
    doc = load_labels(path, expected_fingerprint=fingerprint(bag).to_dict())
    assert doc is not None, f"no label file at {path}"
    return doc


def tune_recording(client: object) -> object:
    """The tune recording in the viewer (its id starts with ``tune-``)."""
    state = client.get_state()  # type: ignore[attr-defined]
    recs = [r for r in state.recordings if ":tune-" in r.store_id]
    assert len(recs) == 1, state.recordings
    return recs[0]


@needs_viewer
def test_tune_cli_session_with_a_headless_viewer(bag: BagTruth, env: dict[str, str],
                                                 tmp_path: Path) -> None:
    """No display: tune starts a headless viewer, says so, and a user's commands on stdin
    tune, move the viewer's cursor, edit there and end up in the label file."""
    from rerun.experimental import ViewerClient

    labels = tmp_path / "labels"
    start_ns = bag.spec.start_ns
    with tune([str(bag.path), "--labels-dir", str(labels), "--user", USER], env) as t:
        assert t.wait_for("no display").endswith("starting the viewer headless; connect to it "
                                                  "with `rerun --connect URL` to look")
        line = t.wait_for("headless viewer at rerun+http://127.0.0.1:")
        url = line.split(" at ", 1)[1].split(" ", 1)[0]
        viewer_pid = int(line.rsplit("pid ", 1)[1].rstrip(")"))
        t.wait_for("ready:")
        client = ViewerClient.connect(url)
        path = label_path(bag.path, labels)
        created = load(path, bag.path)
        assert created.history == () and all(s.source == "auto" for s in created.segments)

        # Each message in the user's words: what changed, old -> new, times from the start.
        reply = t.send("set alpha_offset 0.3")
        assert reply.startswith("alpha_offset ") and " -> 0.3: thresholds T_contact " in reply
        reply = t.send("set alpha_offset 5")
        assert reply.startswith("error: alpha_offset=5.0 is out of range: must be in [0, 1]")
        assert t.proc.poll() is None  # refused, and the session goes on
        assert load(path, bag.path).params["alpha_offset"] == 0.3

        assert t.send("goto 4.0").startswith("cursor at 4.000 s (viewer)")
        rec = tune_recording(client)
        # goto moves the cursor on the seconds-from-the-bag's-start timeline the layouts show
        assert rec.current_timeline == paths.SECONDS_TIMELINE  # type: ignore[attr-defined]
        assert rec.current_time == 4 * NS_PER_S  # type: ignore[attr-defined]
        timeline = next(tl for tl in rec.timelines  # type: ignore[attr-defined]
                        if tl.name == paths.TIMELINE)
        assert timeline.start == start_ns  # the whole bag is in the viewer

        reply = t.send("split")
        assert reply.startswith("split leaf ") and " s at 4.000 s; " in reply
        reply = t.send("relabel twig")
        assert reply.startswith("relabel 4.000-") and " s leaf -> twig; " in reply
        assert "twig [4.000" in reply
        relabelled = reply.split(";")[0]
        assert t.send("undo").startswith(f"undid: {relabelled};")
        assert t.send("redo").startswith(f"redid: {relabelled};")
        assert t.send("delete").startswith("delete twig 4.000-")
        assert t.send("quit").startswith("labels saved in")
        assert t.finish() == 0

    doc = load(path, bag.path)
    assert doc.params["alpha_offset"] == 0.3
    assert [e.op for e in doc.history] == ["replace_auto", "split", "relabel", "delete"]
    for edit in doc.history:
        assert edit.user == USER
        assert datetime.fromisoformat(edit.time).utcoffset() is not None
    assert doc.history[1].args == {"t": 4.0}
    assert doc.history[2].args == {"t": 4.0, "label": "twig"}
    # The first contact was split at 4 s; its second (relabelled) half deleted.
    first = next(s for s in doc.segments if s.contact)
    assert first.source == "manual" and first.label == "leaf"
    assert abs(first.start_s - 3.0) < 0.05 and first.end_s == 4.0
    assert not any(s.start_s <= 4.5 < s.end_s for s in doc.segments)
    assert all(s.label != "twig" for s in doc.segments)
    assert backup_path(path).exists()
    _wait_until(lambda: not _alive(viewer_pid), f"the headless viewer (pid {viewer_pid}) to end")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@needs_viewer
def test_tune_session_edits_at_the_viewers_cursor(bag: BagTruth, tmp_path: Path) -> None:
    """A live tune in a real headless viewer: edits act where the user put the viewer's time
    cursor, and the current generation's lane shows exactly the label file's intervals
    (checked in a copy of the recording written beside the viewer's)."""
    rrd = tmp_path / "tune.rrd"
    with HeadlessViewer([]) as viewer:
        rec = rr.RecordingStream(paths.APP_ID, recording_id="tune-library-test")
        rec.set_sinks(rr.FileSink(str(rrd)),
                      rr.GrpcSink(f"rerun+http://127.0.0.1:{viewer.port}/proxy"))
        rec.set_log_time_enabled(False)
        try:
            session = TuneCommands(open_live_tune(
                bag.path, rec, settings=SessionSettings(labels_dir=tmp_path), user=USER,
                client=viewer.client))
            tuning = session.session
            # The session paused the viewer at the first camera frame (planted 10 ms after the
            # bag's first message), so the camera shows a picture, not an empty view.
            first_frame_s = (int(bag.image_times_ns[0]) - bag.spec.start_ns) / NS_PER_S
            assert first_frame_s > 0 and session.cursor_s() == pytest.approx(first_frame_s,
                                                                             abs=1e-9)
            assert session.live.open_s == pytest.approx(first_frame_s, abs=1e-9)
            # The user scrubs in the viewer: the next edit acts there, not at the last goto.
            viewer.client.set_time(paths.TIMELINE,
                                   timestamp=np.datetime64(bag.spec.start_ns + 10 * NS_PER_S, "ns"),
                                   play_state="paused")
            deadline = time.monotonic() + 5
            while session.cursor_s() != 10.0 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert session.cursor_s() == 10.0
            out = session.execute("split")
            assert out.ok and out.changed, out.message
            assert any(s.end_s == 10.0 and s.source == "manual" for s in tuning.doc.segments)
            viewer.client.set_time(paths.TIMELINE,
                                   timestamp=np.datetime64(bag.spec.start_ns + 9_500_000_000, "ns"),
                                   play_state="paused")
            while session.cursor_s() != 9.5 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert session.execute("start").ok  # the first half now starts at 9.5 s
            assert any(s.start_s == 9.5 and s.end_s == 10.0 for s in tuning.doc.segments)

            # A parameter change keeps both manual intervals and replaces the auto ones.
            before_auto = [s for s in tuning.doc.segments if s.source == "auto"]
            out = session.execute("step alpha +1")
            # A latency is measured and reported (its size is benchmarks/bench_tune.py's job).
            assert out.ok and out.latency_ms is not None and out.latency_ms > 0
            assert f"[re-logged in {out.latency_ms:.1f} ms]" in out.message
            manual = [s for s in tuning.doc.segments if s.source == "manual"]
            assert [(s.start_s, s.end_s) for s in manual] == [(9.5, 10.0), (10.0, manual[1].end_s)]
            assert tuning.params.alpha_offset == pytest.approx(0.16)
            assert [s for s in tuning.doc.segments if s.source == "auto"] != [] and before_auto
            refused = session.execute("set beta 0")
            assert not refused.ok and "(0, 1]" in refused.message
            saved = load(session.label_path, bag.path)
            assert saved == tuning.doc  # every change saved at once
            assert [e.op for e in saved.history] == ["split", "set_start", "replace_auto"]
            state = viewer.client.get_state()
            assert any(r.store_id.endswith(":tune-library-test") for r in state.recordings)

            for command in ("set gamma 0.05", "preset tree_classifier", "set delta_min 0.3",
                            "undo"):
                out = session.execute(command)
                assert out.ok, f"{command}: {out.message}"
            out = session.execute("goto 99")
            assert not out.ok and out.message.startswith("goto 99: must be in [0, ")
            assert tuning.doc.preset == "tree_classifier" and tuning.params.beta_factor == 0.1
            assert [e.op for e in tuning.doc.history] == [
                "split", "set_start", "replace_auto", "replace_auto", "replace_auto"]
            session.close()
        finally:
            rec.flush()
            rec.disconnect()
    doc = load(session.label_path, bag.path)
    assert doc == tuning.doc
    # What the current generation's lane shows is exactly the label file's intervals.
    lane = _lane_at(rrd, paths.tune_lane(tuning.generation.number))
    start_ns = bag.spec.start_ns
    for t_ns, state in lane.items():
        here = [s for s in doc.segments
                if start_ns + round(s.start_s * NS_PER_S) <= t_ns < start_ns + round(s.end_s * NS_PER_S)]
        shown = (here[0].label + (" (manual)" if here[0].source == "manual" else "")) if here else ""
        assert state == shown, f"lane at {(t_ns - start_ns) / NS_PER_S} s"
    assert {start_ns + round(s.start_s * NS_PER_S) for s in doc.segments} <= set(lane)


def _lane_at(rrd: Path, entity: str) -> dict[int, str]:
    """The state a lane shows at each logged time: the last row logged at that time wins."""
    from rerun.chunk import RrdReader

    rows: list[tuple[bytes, int, str]] = []
    for chunk in RrdReader(rrd).stream().filter(content=entity).to_chunks():
        batch = chunk.to_record_batch()
        if paths.TIMELINE not in batch.schema.names or "StateChange:state" not in batch.schema.names:
            continue
        ids = batch.column("rerun.controls.RowId").to_pylist()
        times = batch.column(paths.TIMELINE).cast(pa.int64()).to_pylist()
        for row_id, t, state in zip(ids, times, batch.column("StateChange:state").to_pylist(),
                                    strict=True):
            rows.append((row_id, t, state[0] if isinstance(state, list) else state))
    lane: dict[int, str] = {}
    for _, t, state in sorted(rows):
        lane[t] = state
    return lane


def test_tune_kill_right_after_a_command_leaves_a_loadable_file(
        bag: BagTruth, env: dict[str, str], tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    path = label_path(bag.path, labels)
    with tune([str(bag.path), "--save", str(tmp_path / "k.rrd"), "--labels-dir", str(labels),
               "--user", USER], env) as t:
        t.wait_for("ready:")
        assert " -> 0.3: thresholds " in t.send("set alpha_offset 0.3")
        assert t.proc.stdin is not None
        # A burst of changes, and SIGKILL while they are being applied and saved.
        t.proc.stdin.write("".join(f"set alpha_offset {0.2 + i / 100:.2f}\n" for i in range(30)))
        t.proc.stdin.flush()
        t.wait_for("> set alpha_offset 0.2")
        t.proc.send_signal(signal.SIGKILL)
        t.proc.wait(timeout=10)
    doc = load(path, bag.path)  # complete: the old or the new document, never half of one
    assert doc.history and all(e.op == "replace_auto" for e in doc.history)
    assert 0.2 <= doc.params["alpha_offset"] <= 0.3
    assert json.loads(path.read_text())["schema_version"] == SCHEMA_VERSION


def test_tune_refuses_a_corrupt_label_file_and_leaves_it(
        bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    labels = tmp_path / "labels"
    labels.mkdir()
    path = label_path(bag.path, labels)
    path.write_text('{"schema_version": 1, "segments": [')
    before = path.read_bytes()
    status = main(["tune", str(bag.path), "--save", str(tmp_path / "c.rrd"),
                   "--labels-dir", str(labels)])
    assert status == 3
    assert "not valid JSON" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_tune_refuses_a_label_file_another_editor_holds(
        bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One editor a label file, ``annotate`` included: a tune that finds its lock held by a
    live process stops at once, naming the file and the holder, and writes nothing."""
    labels = tmp_path / "labels"
    path = label_path(bag.path, labels)
    with lock_held_elsewhere(path) as pid:
        status = main(["tune", str(bag.path), "--save", str(tmp_path / "l.rrd"),
                       "--labels-dir", str(labels)])
        err = capsys.readouterr().err
        assert status == 3, err
        assert str(path) in err and f"process {pid}" in err
        assert "annotate, page on port 8123" in err and "Traceback" not in err
        assert not path.exists() and not (tmp_path / "l.rrd").exists()
    # The holder gone (however it ended), the kernel has released its lock: tune opens,
    # holds the lock while it runs (a second tune is refused) and releases it on closing.
    settings = TuneSettings(bags=BagSettings(labels_dir=labels),
                            viewer=TuneViewer(save=tmp_path / "l.rrd"))
    with open_tune(bag.path, settings):
        assert path.with_name(path.name + ".lock").exists()
        with pytest.raises(LabelFileError, match=f"process {os.getpid()}.*tune"):
            open_tune(bag.path, settings)
    assert not path.with_name(path.name + ".lock").exists()
    open_tune(bag.path, settings).close()


def _wait_until(predicate: Callable[[], bool], what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_tune_keys_on_a_terminal(bag: BagTruth, env: dict[str, str], tmp_path: Path) -> None:
    """On a TTY single keys drive the session; SIGTERM ends it with everything saved."""
    labels = tmp_path / "labels"
    path = label_path(bag.path, labels)
    master, slave = pty.openpty()
    try:
        with tune([str(bag.path), "--save", str(tmp_path / "keys.rrd"), "--labels-dir",
                   str(labels), "--user", USER], env, stdin=slave) as t:
            t.wait_for("ready:")

            def alpha() -> float | None:
                with contextlib.suppress(Exception):
                    return float(load(path, bag.path).params["alpha_offset"])
                return None

            os.write(master, b"A")
            _wait_until(lambda: alpha() == 0.16, "A (alpha +1 step)")
            os.write(master, b"AA")
            _wait_until(lambda: alpha() == 0.18, "AA")
            os.write(master, b"u")
            _wait_until(lambda: alpha() == 0.17, "u (undo)")
            # Keys are handled in order: four nudges put the cursor 4 s after the first camera
            # frame (where the session starts it, 10 ms into the bag), then r prompts.
            os.write(master, b">>>>r")
            time.sleep(0.5)
            os.write(master, b"twig\n")
            _wait_until(lambda: any(s.label == "twig"
                                    for s in load(path, bag.path).segments), "r twig (relabel)")
            t.proc.send_signal(signal.SIGTERM)
            assert t.proc.wait(timeout=20) == 143
    finally:
        os.close(master)
        os.close(slave)
    doc = load(path, bag.path)
    assert [e.op for e in doc.history] == ["replace_auto", "replace_auto", "relabel"]
    first_frame_s = (int(bag.image_times_ns[0]) - bag.spec.start_ns) / NS_PER_S
    assert doc.history[-1].args["t"] == round(first_frame_s + 4.0, 3)
    assert doc.history[-1].user == USER
    assert doc.params["alpha_offset"] == 0.17


def test_all_frames_is_a_viewer_option_and_its_help_gives_the_budget(tmp_path: Path) -> None:
    from contact_viewer.cli import build_parser
    from contact_viewer.viewer.frame_budget import LIVE_FRAME_BUDGET_BYTES

    parser = build_parser()
    assert parser.parse_args(["tune", "x.bag"]).all_frames is False
    assert parser.parse_args(["tune", "x.bag", "--all-frames"]).all_frames is True
    tune_parser = next(p for a in parser._subparsers._group_actions  # type: ignore[union-attr]
                       for name, p in a.choices.items() if name == "tune")
    help_text = " ".join(tune_parser.format_help().split())
    assert f"thinned to {LIVE_FRAME_BUDGET_BYTES >> 20} MiB" in help_text

"""The annotate page's server in this process, called as the page calls it (no browser): the
token, the files, the actions on the tune session (the label file read back against the
planted contacts), one editing page, loopback-only ports, and a bag that cannot be tuned."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer

from blueprints import paths
from contact_viewer.annotate.assets import viewer_static_dir
from contact_viewer.annotate.controller import EDITOR_TIMEOUT_S, AnnotatePage
from contact_viewer.annotate.evaluation import TrialWindows, trial_predictions
from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings, open_annotate
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import StreamError
from contact_viewer.segments.classes import CLASSES
from contact_viewer.session.tuning import STEPS
from contact_viewer.synthetic import BagTruth


def _get(url: str, headers: dict[str, str] | None = None) -> tuple[int, dict[str, str], bytes]:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=30) as r:
            return r.status, dict(r.headers), r.read(4096)
    except urllib.error.HTTPError as err:
        return err.code, dict(err.headers), err.read()


def _call(run: AnnotateRun, what: str, body: dict[str, Any] | None = None, page: str = "p1"
          ) -> tuple[int, dict[str, Any]]:
    return _send(run, what, None if body is None else json.dumps(body).encode(), page)


def _send(run: AnnotateRun, what: str, data: bytes | None, page: str = "p1"
          ) -> tuple[int, dict[str, Any]]:
    """``data`` as it is to ``api/what`` (a GET when None): (status, JSON answer)."""
    url = f"http://127.0.0.1:{run.server.port}/{run.server.token}/api/{what}?page={page}"
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


def _label_file(run: AnnotateRun) -> dict[str, Any]:
    assert run.page.label_path is not None
    return json.loads(run.page.label_path.read_text(encoding="utf-8"))


def test_every_request_needs_the_token(served: AnnotateRun) -> None:
    base = f"http://127.0.0.1:{served.server.port}"
    token = served.server.token
    assert _get(f"{base}/")[0] == 403
    assert _get(f"{base}/?token=wrong")[0] == 403
    assert _get(f"{base}/wrong/api/state")[0] == 403
    assert _get(f"{base}/api/state")[0] == 403
    status, _, body = _get(f"{base}/?token={token}")
    assert status == 200 and b"annotate" in body
    assert _get(f"{base}/api/state", {"X-Token": token})[0] == 200
    status, headers, _ = _get(f"{base}/{token}/viewer/widget.js")
    assert status == 200 and headers["Content-Type"].startswith("text/javascript")
    status, headers, head = _get(f"{base}/{token}/viewer/re_viewer_bg.wasm")
    assert status == 200 and headers["Content-Type"] == "application/wasm"
    assert head[:4] == b"\0asm"
    wasm = viewer_static_dir() / "re_viewer_bg.wasm"
    assert int(headers["Content-Length"]) == wasm.stat().st_size
    assert _get(f"{base}/{token}/static/../../etc/passwd")[0] == 404


def test_every_port_is_on_loopback(served: AnnotateRun) -> None:
    """The page server and the recording's gRPC server listen on 127.0.0.1 only."""
    listening = [c.laddr for c in psutil.Process().net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN]
    ports = {a.port for a in listening}
    grpc_port = int(served.grpc_url.rsplit(":", 1)[1].split("/")[0])
    assert {served.server.port, grpc_port} <= ports
    assert {a.ip for a in listening} == {"127.0.0.1"}


def test_actions_edit_the_label_file(served: AnnotateRun, leaf_bag: BagTruth) -> None:
    status, state = _call(served, "state")
    assert status == 200 and state["phase"] == "ready" and state["read_only"] is None
    planted = leaf_bag.contacts_s
    contacts = [(s["start_s"], s["end_s"]) for s in state["intervals"] if s["contact"]]
    assert contacts == [(pytest.approx(a, abs=0.05), pytest.approx(b, abs=0.05))
                        for a, b in planted]
    assert state["label_path"] == str(served.page.label_path) and state["saved"] is True

    status, answer = _call(served, "action", {"op": "set", "param": "alpha_offset", "value": 0.3})
    assert status == 200 and answer["ok"], answer
    assert answer["state"]["generation"] == 1
    assert answer["state"]["t_contact"] > state["t_contact"]  # a higher alpha, a higher T
    assert _label_file(served)["params"]["alpha_offset"] == 0.3

    t_split = round((planted[1][0] + planted[1][1]) / 2, 3)
    for body in ({"op": "edit", "name": "split", "t": t_split},
                 {"op": "edit", "name": "relabel", "t": t_split + 0.5, "label": "trunk"},
                 {"op": "edit", "name": "relabel", "t": t_split - 0.5, "label": "twig"},
                 {"op": "undo"}, {"op": "save"}):
        status, answer = _call(served, "action", body)
        assert status == 200 and answer["ok"], (body, answer)
    doc = _label_file(served)
    contacts = [s for s in doc["segments"] if s["contact"]]
    assert [(s["label"], s["source"]) for s in contacts] == [
        ("leaf", "auto"), ("leaf", "manual"), ("trunk", "manual")]
    assert contacts[1]["end_s"] == contacts[2]["start_s"] == t_split
    assert contacts[1]["start_s"] == pytest.approx(planted[1][0], abs=0.05)
    assert contacts[2]["end_s"] == pytest.approx(planted[1][1], abs=0.05)
    assert [h["op"] for h in doc["history"]] == ["replace_auto", "split", "relabel"]
    assert {h["user"] for h in doc["history"]} == {"ana"}
    assert answer["state"]["can_redo"] is True


def test_the_strip_is_the_sessions_data_on_one_axis(served: AnnotateRun, leaf_bag: BagTruth
                                                    ) -> None:
    """api/strip: the current generation's envelope (dB, one value a 5.8 ms frame) and
    thresholds, the document's intervals, |F| and the force check, the mel's extent; it
    follows a move (``op: move``) and a slider."""
    base = f"http://127.0.0.1:{served.server.port}/{served.server.token}/api/"
    assert _get(f"http://127.0.0.1:{served.server.port}/api/strip")[0] == 403
    status, strip = _call(served, "strip")
    assert status == 200
    session = served.page.session
    assert session is not None
    result = session.result
    assert strip["frame"]["hop_s"] == pytest.approx(128 / 22050)
    assert len(strip["envelope"]["db"]) == result.envelope.size
    loud = max(strip["envelope"]["db"])
    assert loud == pytest.approx(20 * np.log10(result.envelope.max()), abs=0.01)
    assert strip["thresholds_db"]["contact"] == pytest.approx(20 * np.log10(result.t_contact))
    assert strip["thresholds_db"]["non_contact"] == pytest.approx(
        20 * np.log10(result.t_non_contact))
    # The envelope is above T_contact inside the planted contacts, below outside.
    env = strip["envelope"]
    t_of = lambda k: env["t0_s"] + k * env["dt_s"]  # noqa: E731
    (c0, c1), _ = leaf_bag.contacts_s
    inside = [v for k, v in enumerate(env["db"]) if c0 + 0.3 < t_of(k) < c1 - 0.3]
    outside = [v for k, v in enumerate(env["db"]) if 0.5 < t_of(k) < c0 - 0.3]
    assert min(inside) > strip["thresholds_db"]["contact"] > max(outside)
    assert [s["start_s"] for s in strip["intervals"]] == [s.start_s for s in session.doc.segments]
    force = strip["force"]
    assert len(force["t_s"]) == len(force["n"]) > 100 and force["threshold_n"] > 0
    assert [tuple(i) for i in force["intervals"]] == [
        (pytest.approx(a, abs=0.05), pytest.approx(b, abs=0.05)) for a, b in leaf_bag.contacts_s]
    mel = strip["mel"]
    assert mel["rows"] == 128 and mel["t0_s"] < 0.01 and abs(mel["t1_s"] - strip["duration_s"]) < 0.05
    status, headers, head = _get(base + "mel.png")
    assert status == 200 and headers["Content-Type"] == "image/png" and head[:4] == b"\x89PNG"

    contact = next(i for i, s in enumerate(strip["intervals"]) if s["contact"])
    edge = strip["intervals"][contact]["start_s"]
    status, answer = _call(served, "action", {"op": "move", "t": edge, "to": edge - 0.25})
    assert status == 200 and answer["ok"], answer
    assert answer["message"] == f"move edge {edge:.3f} s -> {edge - 0.25:.3f} s"
    _, strip = _call(served, "strip")
    moved = strip["intervals"][contact]
    assert moved["start_s"] == pytest.approx(edge - 0.25, abs=1e-6) and moved["manual"]
    assert _label_file(served)["history"][-1]["op"] == "move_edge"
    before = strip["thresholds_db"]["contact"]
    _call(served, "action", {"op": "set", "param": "alpha_offset", "value": 0.4})
    _, strip = _call(served, "strip")
    assert strip["thresholds_db"]["contact"] > before and strip["generation"] == 2
    status, answer = _call(served, "action", {"op": "move", "t": edge + 0.123, "to": 1.0})
    assert status == 200 and not answer["ok"] and "no interval starts or ends" in answer["message"]


def test_the_state_names_where_the_cursor_opens(served: AnnotateRun, leaf_bag: BagTruth) -> None:
    """open_s: the first camera frame, seconds from the bag's start (the page seeks there)."""
    _, state = _call(served, "state")
    first = (int(leaf_bag.image_times_ns[0]) - served.page.start_ns) / 1e9
    assert state["open_s"] == pytest.approx(first, abs=1e-6) and state["open_s"] > 0


def _post(run: AnnotateRun, data: bytes, page: str = "p1") -> tuple[int, dict[str, Any]]:
    """POST ``data`` as it is to api/action: (status, JSON answer)."""
    return _send(run, "action", data, page)


def _not_json(text: str) -> str:
    try:
        json.loads(text)
    except ValueError as err:
        return str(err)
    raise AssertionError(f"{text!r} is JSON")


#: Malformed requests (not an object, not JSON, a value of the wrong type, an unknown op):
#: 400, {ok: false, message, state}. Well-formed actions the session refuses: 200, an
#: action's answer with ok false and no timings, the page's message "refused: ...".
@pytest.mark.parametrize(("body", "status", "message"), [
    ({"op": "edit", "name": "split", "t": 1e9}, 200,
     "cannot split: no interval at t=1000000000.000 s (nearest: {last})"),
    ({"op": "set", "param": "alpha_offset", "value": 7}, 200,
     "alpha_offset=7.0 is out of range: must be in [0, 1]"),
    ({"op": "set", "param": "frame_length", "value": 256}, 200,
     "unknown or non-tunable parameter 'frame_length'; tunable: " + ", ".join(STEPS)),
    ({"op": "edit", "name": "relabel", "t": 4.0}, 200, "relabel needs a class"),
    ({"op": "redo"}, 200, "nothing to redo"),
    ({"op": "edit", "name": "split", "t": "soon"}, 400, "'t' must be a finite number, not 'soon'"),
    ({"op": "step", "param": "alpha_offset", "direction": True}, 400,
     "'direction' must be a finite number, not True"),
    ({"op": "launch"}, 400,
     "unknown action 'launch'; known: set, step, preset, edit, move, undo, redo, save"),
    ([{"op": "undo"}], 400, "an action is a JSON object"),
    ("{op: undo}", 400, _not_json("{op: undo}")),
], ids=["split_nowhere", "out_of_range", "not_tunable", "relabel_no_class", "nothing_to_redo",
        "t_not_a_number", "direction_bool", "unknown_op", "not_an_object", "not_json"])
def test_bad_actions_are_refused_and_change_nothing(served: AnnotateRun, body: Any,
                                                    status: int, message: str) -> None:
    before = _label_file(served)
    _, state = _call(served, "state")
    last = state["intervals"][-1]
    message = message.format(last=f"{last['label']} [{last['start_s']:.3f}, "
                                  f"{last['end_s']:.3f}] s")
    data = body.encode() if isinstance(body, str) else json.dumps(body).encode()
    got, answer = _post(served, data)
    assert (got, answer["ok"], answer["message"]) == (status, False, message), answer
    if status == 200:
        assert (answer["shown_ms"], answer["save_ms"]) == (None, None)
        assert answer["state"]["message"] == f"refused: {message}"
    else:
        assert set(answer) == {"ok", "message", "state"}
        assert answer["state"]["message"] == state["message"]  # not taken for an action
    kept = ("intervals", "history", "generation", "params", "can_undo", "can_redo", "saved")
    assert {k: answer["state"][k] for k in kept} == {k: state[k] for k in kept}
    assert _label_file(served) == before


def test_one_page_edits_the_others_are_read_only(served: AnnotateRun) -> None:
    assert _call(served, "state", page="first")[1]["read_only"] is None
    status, state = _call(served, "state", page="second")
    assert "another page edits" in state["read_only"]
    before = _label_file(served)
    status, answer = _call(served, "action", {"op": "edit", "name": "split", "t": 4.0},
                           page="second")
    assert status == 409 and "read-only" in answer["message"]
    assert _label_file(served) == before
    assert _call(served, "action", {"op": "edit", "name": "split", "t": 4.0},
                 page="first")[1]["ok"]


def test_a_closed_editing_page_hands_over_after_the_timeout(tmp_path: Path) -> None:
    now = [0.0]
    page = AnnotatePage(tmp_path / "x.bag", None, clock=lambda: now[0])
    page.phase = "ready"
    assert page.state("a")["read_only"] is None
    now[0] = EDITOR_TIMEOUT_S - 1
    assert page.state("b")["read_only"]
    now[0] = 2 * EDITOR_TIMEOUT_S  # "a" has not asked for 10 s: its tab was closed
    assert page.state("b")["read_only"] is None
    assert page.state("a")["read_only"]


def test_a_bag_that_cannot_be_tuned_is_a_message_on_the_page(leaf_bag: BagTruth,
                                                             tmp_path: Path) -> None:
    silent = tmp_path / "noaudio_leaf1.bag"
    with AnyReader([leaf_bag.path]) as reader, Writer(silent) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             md5sum=c.digest)
                 for c in reader.connections if c.topic not in ("/audio", "/audio_info")}
        for conn, t_ns, raw in reader.messages():
            if conn.id in conns:
                writer.write(conns[conn.id], t_ns, raw)
    settings = AnnotateSettings(bags=BagSettings(labels_dir=tmp_path / "labels"))
    with open_annotate(silent, settings) as run:
        assert _call(run, "state")[1]["phase"] == "loading"
        with pytest.raises(StreamError, match="no audio"):
            run.load()
        status, state = _call(run, "state")
        assert status == 200
        assert state["phase"] == "failed"
        assert str(silent) in state["error"] and "no audio" in state["error"]
        assert _call(run, "action", {"op": "undo"}) == (400, {
            "ok": False, "message": f"nothing to edit: {state['error']}", "state": state})
    assert not list((tmp_path / "labels").glob("*.contact.json"))


def test_the_strip_has_the_models_rows_only_with_predictions(served: AnnotateRun,
                                                             leaf_bag: BagTruth) -> None:
    """api/strip with a model's windows (``BagSession.predictions``, as ``annotate DIR
    --evaluation`` sets them from predictions.csv): a ``prediction`` row (the predicted class,
    one stride around each window's centre) and an ``errors`` row (``truth -> prediction``
    where the prediction is not the truth under the *current* intervals: a moved edge
    changes them); none without."""
    _, strip = _call(served, "strip")
    assert strip["model"] is None
    session = served.page.session
    assert session is not None
    # Windows of 0.8 s every 0.4 s over the bag, every one predicted the planted class.
    starts = np.arange(0.0, strip["duration_s"] - 0.8, 0.4)
    probs = np.zeros((starts.size, len(CLASSES)), np.float32)
    probs[:, CLASSES.index(leaf_bag.label)] = 1.0
    trial = TrialWindows(leaf_bag.path.name, tuple(CLASSES), starts, starts + 0.8,
                         (None,) * starts.size, probs)
    session.bag.predictions = trial_predictions(trial, session.bag)  # as the dataset page does
    _, strip = _call(served, "strip")
    [(a, b, label)] = strip["model"]["prediction"]  # one class throughout: one merged slot
    assert label == leaf_bag.label
    assert a == pytest.approx(starts[0] + 0.2, abs=1e-5)
    assert b == pytest.approx(starts[-1] + 0.6, abs=1e-5)
    (c0, c1), _ = leaf_bag.contacts_s
    others = {s.label for s in session.doc.segments if not s.contact}

    def wrong_at(errors: list[list[Any]], t: float) -> bool:
        return any(a <= t < b for a, b, _ in errors)

    errors = strip["model"]["errors"]
    assert errors and {kind for _, _, kind in errors} <= {f"{o} -> {leaf_bag.label}"
                                                         for o in others}
    assert wrong_at(errors, c0 - 0.6) and not wrong_at(errors, (c0 + c1) / 2)
    # The truth follows the intervals as edited: the contact started 1.2 s earlier, its
    # windows are no longer errors.
    contact = next(s for s in session.doc.segments if s.contact)
    status, answer = _call(served, "action", {"op": "move", "t": contact.start_s,
                                              "to": contact.start_s - 1.2})
    assert status == 200 and answer["ok"], answer
    _, strip = _call(served, "strip")
    assert not wrong_at(strip["model"]["errors"], c0 - 0.6) and wrong_at(errors, c0 - 0.6)


def test_the_frames_follow_the_session_and_the_copy_on_disk_gets_them_all(
        leaf_bag: BagTruth, tmp_path: Path) -> None:
    """The page's session opens from a pass without camera frames; they follow on a
    companion stream to the recording's server, or (the recording copied to disk, one file
    one stream) into the recording, waited for at close: the copy holds every frame."""
    labels = BagSettings(labels_dir=tmp_path / "labels")
    with open_annotate(leaf_bag.path, AnnotateSettings(bags=labels, user="ana")) as run:
        run.load()
        assert run.live is not None and run.live.frames is not None
        assert run.live.frames.rec is not run.rec and run.live.view.frames_logged == 0
    copies = tmp_path / "copies"
    copies.mkdir()
    with open_annotate(leaf_bag.path, AnnotateSettings(bags=labels, user="ana",
                                                       copy_dir=copies)) as run:
        run.load()
        assert run.live is not None and run.live.frames is not None
        assert run.live.frames.rec is run.rec
    camera = paths.camera(leaf_bag.image_topic or "")
    times = sorted(
        t for c in RrdReader(copies / f"{leaf_bag.path.name}.rrd").stream().filter(
            content=camera).to_chunks() if not c.is_static
        for t in c.to_record_batch().column("bag_time").cast(pa.int64()).to_pylist())
    assert times == leaf_bag.image_times_ns.tolist() and times

"""``contact-viewer annotate`` as a process: its faults as a user meets them. SIGTERM and
Ctrl-C during an edit stop it within seconds with every answered edit in the label file; a
second annotate of the same bag is read-only and says who edits; a file that is not a bag is
one line, no traceback; a port in use is one line naming it, before any page is served; so
is a --model that cannot be used."""

from __future__ import annotations

import http.client
import json
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from annotate_harness import Annotate
from stop_signals import STOP_WITHIN_S

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.labels.store import load_labels
from contact_viewer.synthetic import BagTruth

#: Edits answered before the signal; more are sent until the process stops answering.
EDITS_BEFORE = 8


def _split(t_s: float) -> bytes:
    return json.dumps({"op": "edit", "name": "split", "t": t_s}).encode()


@pytest.mark.parametrize(("sig", "status", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                     (signal.SIGINT, 130, "interrupted")])
def test_a_signal_during_an_edit_keeps_every_answered_edit(
        leaf_bag: BagTruth, tmp_path: Path, start_annotate: Callable[..., Annotate],
        sig: int, status: int, word: str) -> None:
    """Splits are sent back to back, as fast as they are answered, on one connection, and the
    signal goes while one is on its way (sent, not answered). The process stops by itself
    within STOP_WITHIN_S with the signal's status (not the watchdog's doing), every split it
    answered (before and after the signal) is in the label file, which loads, and the lock is
    released. tests/test_stopping.py stops annotate at its URL, while a long bag is logged and
    once ready, idle; a stop that waits for a page's open connection (the page server's
    threads joined on close) passes there and fails here."""
    labels = tmp_path / "labels"
    run = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels))
    run.wait_for(r"^ready: labels in", 90)
    assert run.wait_phase("ready")["read_only"] is None  # this test's page edits
    conn = http.client.HTTPConnection(urlsplit(run.base).netloc, timeout=STOP_WITHIN_S)
    path = f"/{run.token}/api/action?page={run.page_id}"
    answered: list[float] = []
    signalled = None
    for k in range(400):
        t_s = round(0.5 + 0.025 * k, 3)  # inside the interval the previous split made
        try:
            conn.request("POST", path, _split(t_s), {"Content-Type": "application/json"})
            if k == EDITS_BEFORE:
                run.proc.send_signal(sig)
                signalled = time.monotonic()
            response = conn.getresponse()
            answer = json.loads(response.read())
        except (OSError, http.client.HTTPException):
            break  # the process has stopped serving
        assert response.status == 200 and answer["ok"], answer
        answered.append(t_s)
    else:
        raise AssertionError(f"annotate still answered {len(answered)} edits after {word}")
    conn.close()
    assert signalled is not None and len(answered) >= EDITS_BEFORE
    code = run.proc.wait(timeout=STOP_WITHIN_S)
    seconds = time.monotonic() - signalled
    out = run.output()
    print(f"{len(answered)} edits answered ({len(answered) - EDITS_BEFORE} after the signal), "
          f"stopped in {seconds:.2f} s")  # shown with -s
    assert (code, seconds < STOP_WITHIN_S) == (status, True), (code, seconds, out)
    label_file = labels / "synthetic_leaf1.contact.json"
    assert any(line == f"{word}; labels saved in {label_file}" for line in out), out
    assert not any("Traceback" in line or "still running" in line for line in out), out
    doc = load_labels(label_file, expected_fingerprint=fingerprint(leaf_bag.path).to_dict())
    assert doc is not None
    ends = {round(seg.end_s, 3) for seg in doc.segments if seg.source == "manual"}
    assert set(answered) <= ends, sorted(set(answered) - ends)
    ops = [h.op for h in doc.history]
    assert set(ops) == {"split"} and len(answered) <= len(ops) <= len(answered) + 1, ops
    assert not (labels / "synthetic_leaf1.contact.json.lock").exists()


def test_a_second_annotate_of_the_bag_is_read_only(leaf_bag: BagTruth, tmp_path: Path,
                                                   start_annotate: Callable[..., Annotate]
                                                   ) -> None:
    labels = tmp_path / "labels"
    first = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels))
    first.wait_for(r"^ready: labels in", 90)
    second = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels))
    warning = second.wait_for(r"warning: read-only: (.*)", 60).group(1)
    assert f"process {first.proc.pid}" in warning
    second.wait_for(r"^ready", 90)
    state = second.wait_phase("ready")
    assert f"process {first.proc.pid}" in state["read_only"]
    contacts = [s for s in state["intervals"] if s["contact"]]
    assert len(contacts) == len(leaf_bag.contacts_s)
    label_file = labels / "synthetic_leaf1.contact.json"
    before = label_file.read_bytes()
    code, answer = second.api("action", {"op": "edit", "name": "split", "t": 4.0})
    assert code == 409 and "read-only" in answer["message"]
    assert label_file.read_bytes() == before
    assert second.stop() == 143
    # The editor goes on, and its lock is its own.
    code, answer = first.api("action", {"op": "edit", "name": "split", "t": 4.0})
    assert code == 200 and answer["ok"]
    assert (labels / "synthetic_leaf1.contact.json.lock").exists()
    assert first.stop() == 143


@pytest.mark.parametrize("kind", ["text", "missing"])
def test_a_bag_that_cannot_be_read_is_one_line(tmp_path: Path, kind: str) -> None:
    """A missing bag fails before the page is served; a text file named .bag once reading
    starts (the page, were one open, would show the same message): one line, exit 2."""
    bad = tmp_path / "notes_leaf1.bag"
    if kind == "text":
        bad.write_text("not a bag\n")
    proc = subprocess.run([sys.executable, "-m", "contact_viewer.cli", "annotate", "--no-browser",
                           str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("contact-viewer: error: "), lines
    assert str(bad) in lines[0]
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "ready" not in proc.stdout
    assert not list(tmp_path.glob("*.contact.json*"))


@pytest.mark.parametrize(("flag", "served", "what"), [("--port", "page", "page"),
                                                     ("--grpc-port", "recording", "gRPC")])
def test_a_port_in_use_is_one_line_naming_it(leaf_bag: BagTruth, tmp_path: Path,
                                             annotate_env: dict[str, str], flag: str,
                                             served: str, what: str) -> None:
    """Another program listens on the page's or the recording's port: exit 5 (ViewerError),
    one line naming the port and the option, no page served, no label file written."""
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        labels = tmp_path / "labels"
        proc = subprocess.run([sys.executable, "-m", "contact_viewer.cli", "annotate",
                               "--no-browser", flag, str(port), "--labels-dir", str(labels),
                               str(leaf_bag.path)],
                              capture_output=True, text=True, timeout=60, env=annotate_env)
    assert proc.returncode == 5, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"contact-viewer: error: cannot serve the {served}: port {port} ({what}) "
                     "on 127.0.0.1 is already in use by "
                     f"another program; choose a free one with {flag} or leave {flag} out"], lines
    assert "open http" not in proc.stdout and "ready" not in proc.stdout
    assert not (labels.exists() and list(labels.iterdir()))


@pytest.mark.parametrize("case", ["not_a_model", "both"])
def test_a_model_that_cannot_be_used_is_one_line(leaf_bag: BagTruth, tmp_path: Path,
                                                 annotate_env: dict[str, str], case: str
                                                 ) -> None:
    """``annotate DIR --model M``: a folder that holds no model, or --model with
    --evaluation, is one line before any page is served."""
    empty = tmp_path / "no_model"
    empty.mkdir()
    extra = ["--evaluation", str(tmp_path)] if case == "both" else []
    proc = subprocess.run([sys.executable, "-m", "contact_viewer.cli", "annotate", "--no-browser",
                           "--labels-dir", str(tmp_path / "labels"), str(leaf_bag.path),
                           "--model", str(empty), *extra],
                          capture_output=True, text=True, timeout=60, env=annotate_env)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode != 0 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("contact-viewer: error: ")
    assert ("not both" in lines[0]) if case == "both" else (str(empty) in lines[0])
    assert "Traceback" not in proc.stderr + proc.stdout and "open http" not in proc.stdout

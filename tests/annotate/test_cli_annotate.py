"""``contact-viewer annotate`` as a process: its faults as a user meets them. SIGTERM and
Ctrl-C stop it within seconds with the label file loadable; a second annotate of the same
bag is read-only and says who edits; a file that is not a bag is one line, no traceback; a
port in use is one line naming it, before any page is served; so is a --model that cannot
be used."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from annotate_harness import Annotate

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.labels.store import load_labels
from contact_viewer.synthetic import BagTruth


@pytest.mark.parametrize(("sig", "status", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                     (signal.SIGINT, 130, "interrupted")])
def test_a_signal_stops_it_with_the_labels_saved(leaf_bag: BagTruth, tmp_path: Path,
                                                 start_annotate: Callable[..., Annotate],
                                                 sig: int, status: int, word: str) -> None:
    labels = tmp_path / "labels"
    run = start_annotate(str(leaf_bag.path), "--labels-dir", str(labels))
    run.wait_for(r"^ready: labels in", 90)
    code, answer = run.api("action", {"op": "edit", "name": "split", "t": 4.0})
    assert code == 200 and answer["ok"], answer
    started = time.monotonic()
    assert run.stop(sig, timeout_s=10.0) == status
    assert time.monotonic() - started < 10.0
    out = run.output()
    label_file = labels / "synthetic_leaf1.contact.json"
    assert any(line == f"{word}; labels saved in {label_file}" for line in out), out
    doc = load_labels(label_file, expected_fingerprint=fingerprint(leaf_bag.path).to_dict())
    assert doc is not None and [h.op for h in doc.history] == ["split"]
    assert any(s.end_s == 4.0 and s.source == "manual" for s in doc.segments)
    assert not (labels / "synthetic_leaf1.contact.json.lock").exists()
    assert not any("Traceback" in line for line in out)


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

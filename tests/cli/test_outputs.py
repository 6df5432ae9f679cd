"""`contact-viewer BAG --serve` binds loopback only; `--connect` reaches a running viewer."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from contact_viewer.viewer.screenshot import HeadlessViewer, free_port, vulkan_missing

CLI = [sys.executable, "-m", "contact_viewer.cli"]


def _listening(pid_tree: set[int], ports: set[int]) -> dict[int, str]:
    found = {}
    for conn in psutil.net_connections(kind="tcp"):
        if conn.status == psutil.CONN_LISTEN and conn.laddr.port in ports and conn.pid in pid_tree:
            found[conn.laddr.port] = conn.laddr.ip
    return found


def test_serve_binds_loopback_and_stops_on_sigterm(ros1_bag, tmp_path: Path) -> None:
    grpc_port, web_port = free_port(), free_port()
    proc = subprocess.Popen([*CLI, str(ros1_bag.path), "--serve", "--port", str(grpc_port),
                             "--web-port", str(web_port)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60
        found: dict[int, str] = {}
        while time.monotonic() < deadline and len(found) < 2:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else b""
            tree = {proc.pid} | {c.pid for c in psutil.Process(proc.pid).children(recursive=True)}
            found = _listening(tree, {grpc_port, web_port})
            time.sleep(0.2)
        assert found == {grpc_port: "127.0.0.1", web_port: "127.0.0.1"}
        children = psutil.Process(proc.pid).children(recursive=True)
        assert proc.stdout is not None
        # Read the raw pipe: a buffered readline would hide lines from select().
        printed = ""
        while "press Ctrl-C" not in printed:
            assert select.select([proc.stdout], [], [], deadline - time.monotonic())[0], printed
            chunk = os.read(proc.stdout.fileno(), 4096).decode()
            assert chunk, f"contact-viewer exited early: {printed}"
            printed += chunk
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    assert b"Traceback" not in err
    assert f"rerun+http://127.0.0.1:{grpc_port}/proxy" in printed
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, "the web viewer server outlived contact-viewer"


@pytest.mark.skipif(vulkan_missing() is not None and not os.environ.get(
    "CONTACT_VIEWER_REQUIRE_VIEWER"), reason=str(vulkan_missing()))
def test_connect_sends_the_recording_to_a_running_viewer(ros1_bag, tmp_path: Path) -> None:
    from contact_viewer.bag.fingerprint import fingerprint

    with HeadlessViewer([], timeout_s=60) as viewer:
        url = f"rerun+http://127.0.0.1:{viewer.port}/proxy"
        done = subprocess.run([*CLI, str(ros1_bag.path), "--connect", url],
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        loaded = viewer.wait_loaded()
        state = viewer.client.get_state()
        ids = {str(r.store_id) for r in state.recordings}
        assert any(fingerprint(ros1_bag.path).recording_id in i for i in ids), ids
        assert "bag_time" in loaded.timelines

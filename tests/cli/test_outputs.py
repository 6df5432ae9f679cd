"""Outputs of `contact-viewer BAG`: `--serve` binds loopback only and fails at once on a port in
use; the spawned viewer listens on 127.0.0.1 only; `--connect` reaches a running viewer."""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from viewer_harness import HeadlessViewer, free_port, vulkan_missing

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.viewer.process import rerun_binary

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


def _two_free_ports() -> tuple[int, int]:
    first = free_port()
    second = free_port()
    while second == first:
        second = free_port()
    return first, second


def _listeners(ports: set[int]) -> dict[int, list[tuple[str, int | None]]]:
    """Port -> (address, pid) of every socket listening on it, any process."""
    found: dict[int, list[tuple[str, int | None]]] = {}
    for conn in psutil.net_connections(kind="inet"):
        if conn.status == psutil.CONN_LISTEN and conn.laddr.port in ports:
            found.setdefault(conn.laddr.port, []).append((conn.laddr.ip, conn.pid))
    return found


@pytest.mark.parametrize(("taken", "holder_ip"), [("web viewer", "127.0.0.1"),
                                                  ("gRPC", "127.0.0.1"),
                                                  ("gRPC", "0.0.0.0")])
def test_serve_fails_at_once_when_a_port_is_taken(taken: str, holder_ip: str, ros1_bag,
                                                  tmp_path: Path) -> None:
    """Another program on either port: a non-zero exit with a line naming the port, before any
    bag is read, never "serving", and no server left on the other port."""
    grpc_port, web_port = _two_free_ports()
    port = web_port if taken == "web viewer" else grpc_port
    other = grpc_port if port == web_port else web_port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind((holder_ip, port))
        holder.listen()
        done = subprocess.run([*CLI, str(ros1_bag.path), "--serve", "--port", str(grpc_port),
                               "--web-port", str(web_port)], capture_output=True, text=True,
                              timeout=60, cwd=tmp_path)
        left = _listeners({other})
    printed = done.stdout + done.stderr
    assert done.returncode != 0, printed
    assert "serving" not in printed and "Traceback" not in printed
    named = [line for line in done.stderr.splitlines() if f"port {port} ({taken})" in line]
    assert len(named) == 1 and "in use" in named[0], done.stderr
    assert str(ros1_bag.path) not in done.stdout, "it read the bag before failing"
    assert left == {}, f"something still listens on port {other}: {left}"


@pytest.mark.skipif(vulkan_missing() is not None and not os.environ.get(
    "CONTACT_VIEWER_REQUIRE_VIEWER"), reason=str(vulkan_missing()))
def test_spawned_viewer_listens_on_loopback_only(ros1_bag, tmp_path: Path) -> None:
    """`contact-viewer BAG` with a display starts the real viewer binary, detached, bound to
    127.0.0.1 only, and the recording reaches it. There is no display here, so the command
    runs the real binary through a two-line script that adds ``--headless``."""
    port = free_port()
    script = tmp_path / "rerun-headless"
    script.write_text(f'#!/bin/sh\nexec "{rerun_binary()}" --headless --renderer vulkan "$@"\n')
    script.chmod(0o755)
    env = {**os.environ, "DISPLAY": ":99", "RERUN_CLI_PATH": str(script)}
    env.pop("WAYLAND_DISPLAY", None)
    viewer_pid = None
    try:
        done = subprocess.run([*CLI, str(ros1_bag.path), "--port", str(port)], env=env,
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
        found = _listeners({port}).get(port, [])
        viewer_pid = next((pid for _, pid in found if pid is not None), None)
        assert done.returncode == 0, done.stderr
        assert "no display" not in done.stderr and not list(tmp_path.glob("*.rrd"))
        assert viewer_pid is not None, f"nothing listens on {port} after the command: {found}"
        viewer = psutil.Process(viewer_pid)
        assert viewer.exe() == str(rerun_binary().resolve())
        listening = {(c.laddr.ip, c.laddr.port) for c in viewer.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN}
        assert listening == {("127.0.0.1", port)}, listening
        from rerun.experimental import ViewerClient

        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        deadline = time.monotonic() + 60
        want = fingerprint(ros1_bag.path).recording_id
        ids: set[str] = set()
        while time.monotonic() < deadline and not any(want in i for i in ids):
            ids = {str(r.store_id) for r in client.get_state().recordings}
            time.sleep(0.2)
        assert any(want in i for i in ids), ids
    finally:
        if viewer_pid is not None:  # detached on purpose: the test ends the viewer it caused
            with contextlib.suppress(psutil.NoSuchProcess):
                proc = psutil.Process(viewer_pid)
                proc.terminate()
                proc.wait(timeout=10)


@pytest.mark.skipif(vulkan_missing() is not None and not os.environ.get(
    "CONTACT_VIEWER_REQUIRE_VIEWER"), reason=str(vulkan_missing()))
def test_spawn_uses_a_viewer_already_listening(ros1_bag, tmp_path: Path) -> None:
    """As rr.spawn() does: a viewer on the port gets the recording, no second one starts
    (the viewer binary named here would fail if it were run)."""
    fails = tmp_path / "not-rerun"
    fails.write_text("#!/bin/sh\nexit 3\n")
    fails.chmod(0o755)
    env = {**os.environ, "DISPLAY": ":99", "RERUN_CLI_PATH": str(fails)}
    with HeadlessViewer([], timeout_s=60) as viewer:
        done = subprocess.run([*CLI, str(ros1_bag.path), "--port", str(viewer.port)], env=env,
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert "already listening" in done.stderr
        loaded = viewer.wait_loaded()
        ids = {str(r.store_id) for r in viewer.client.get_state().recordings}
        assert any(fingerprint(ros1_bag.path).recording_id in i for i in ids), ids
        assert "bag_time" in loaded.timelines

"""The one viewer-process manager: ports checked first, loopback only, stopped however Python ends.

These run the real ``rerun`` binary as a gRPC server (``--serve-grpc``: no window, no Vulkan
needed); the viewer itself is exercised by test_headless_viewer.py and tests/cli/test_outputs.py.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import psutil
import pytest

from contact_viewer.errors import ViewerError
from contact_viewer.viewer.process import ViewerProcess, accepts, free_port, rerun_binary


def _listening(pid: int) -> set[tuple[str, int]]:
    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN}


def _gone(pid: int, timeout_s: float = 10.0) -> bool:
    try:
        psutil.Process(pid).wait(timeout=timeout_s)
    except psutil.NoSuchProcess:
        return True
    except psutil.TimeoutExpired:
        return False
    return True


def test_listens_on_loopback_only_and_close_stops_it() -> None:
    server = ViewerProcess(["--serve-grpc"]).start(connect=False)
    pid = server.pid
    assert pid is not None and server.alive()
    assert psutil.Process(pid).exe() == str(rerun_binary().resolve())
    assert _listening(pid) == {("127.0.0.1", server.port)}
    assert server.url == f"rerun+http://127.0.0.1:{server.port}/proxy"
    server.close()
    server.close()  # twice is fine
    assert _gone(pid)
    assert not accepts("127.0.0.1", server.port)


@pytest.mark.parametrize("holder_ip", ["127.0.0.1", "0.0.0.0"])
def test_a_port_in_use_is_named_and_nothing_starts(holder_ip: str) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind((holder_ip, 0))
        holder.listen()
        port = holder.getsockname()[1]
        server = ViewerProcess(["--serve-grpc"], port=port)
        with pytest.raises(ViewerError, match=rf"port {port} \(gRPC\) on 127\.0\.0\.1 is already "
                                              "in use"):
            server.start(connect=False)
        assert server.pid is None
        web = ViewerProcess(["--serve-web"], port=free_port(), web_port=port)
        with pytest.raises(ViewerError, match=rf"port {port} \(web viewer\)"):
            web.start(connect=False)
        assert web.pid is None


def test_an_early_exit_is_reported_with_the_end_of_its_log() -> None:
    broken = ViewerProcess(["--no-such-option"])
    with pytest.raises(ViewerError, match="exited with status") as err:
        broken.start(connect=False)
    assert "--no-such-option" in str(err.value)  # the binary's own complaint
    assert broken.pid is None


def test_a_detached_viewer_outlives_close() -> None:
    viewer = ViewerProcess(["--serve-grpc"], detach=True).start(connect=False)
    pid = viewer.pid
    assert pid is not None
    try:
        viewer.close()
        time.sleep(0.5)
        assert psutil.Process(pid).is_running() and accepts("127.0.0.1", viewer.port)
    finally:
        psutil.Process(pid).terminate()
        assert _gone(pid)


@pytest.mark.parametrize("ending", ["return", "exception", "sys.exit(4)"])
def test_python_ending_any_way_stops_the_server(ending: str) -> None:
    """Nobody calls close(): the server still goes when the Python process ends."""
    code = (
        "import sys\n"
        "from contact_viewer.viewer.process import ViewerProcess\n"
        "server = ViewerProcess(['--serve-grpc']).start(connect=False)\n"
        "print(server.pid, flush=True)\n"
        + {"return": "", "exception": "raise RuntimeError('boom')\n",
           "sys.exit(4)": "sys.exit(4)\n"}[ending]
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == {"return": 0, "exception": 1, "sys.exit(4)": 4}[ending], done.stderr
    pid = int(done.stdout.split()[0])
    assert _gone(pid), f"the server (pid {pid}) outlived Python"

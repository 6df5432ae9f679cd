"""``viewer.sinks``: a recording served from this process on a checked port
(``serve_recording``), and tune's routing (``open_live``).

Rerun's gRPC server sink only logs a port it cannot bind; these tests hold the port with a
real listening socket, as another program would."""

from __future__ import annotations

import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
import rerun as rr

from contact_viewer.errors import OutputError, ViewerError
from contact_viewer.viewer.process import LOOPBACK, accepts
from contact_viewer.viewer.sinks import close_live, confirm_served, open_live, serve_recording


@pytest.fixture
def taken() -> Iterator[int]:
    """A port another program listens on."""
    with socket.socket() as other:
        other.bind((LOOPBACK, 0))
        other.listen()
        yield other.getsockname()[1]


def _rec() -> rr.RecordingStream:
    return rr.RecordingStream("contact-viewer-test", recording_id="serve-test")


def test_a_free_port_is_served() -> None:
    rec = _rec()
    try:
        url = serve_recording(rec, port=None, memory_limit="16MiB",
                              allow_origin="http://127.0.0.1:1")
        port = int(url.rsplit(":", 1)[1].split("/")[0])
        assert url == f"rerun+http://{LOOPBACK}:{port}/proxy" and accepts(LOOPBACK, port)
    finally:
        rec.disconnect()


def test_a_named_port_in_use_is_refused_before_binding(taken: int) -> None:
    rec = _rec()
    with pytest.raises(ViewerError, match=rf"^port {taken} \(gRPC\) on 127\.0\.0\.1 is already "
                                          "in use by another program$"):
        serve_recording(rec, port=taken, memory_limit="16MiB", allow_origin="http://x")


def test_a_port_taken_after_the_check_is_caught(taken: int) -> None:
    """What a lost race leaves: Rerun's server on a port another program holds. Its bind
    failure is only logged; the check after it names the port."""
    rec = _rec()
    rec.set_sinks(rr.GrpcServerSink(bind_ip=LOOPBACK, port=taken))
    with pytest.raises(ViewerError, match=rf"^port {taken} \(gRPC\) .* already in use"):
        confirm_served(rec, taken)
    served = _rec()
    try:  # a served one passes
        url = serve_recording(served, port=None, memory_limit="16MiB", allow_origin="http://x")
        confirm_served(served, int(url.rsplit(":", 1)[1].split("/")[0]))
    finally:
        served.disconnect()


def test_a_native_viewer_that_cannot_start_is_one_error(taken: int,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """``open_live`` (tune's routing) checks the started viewer's port as ``Sinks`` does and
    wraps what fails the same way; nothing is left connected."""
    monkeypatch.setenv("DISPLAY", ":0")  # a display: a native viewer, no headless fallback
    with pytest.raises(ViewerError, match=rf"^cannot start the viewer: port {taken} \(gRPC\) "
                                          r"on 127\.0\.0\.1 is already in use"):
        open_live(_rec(), port=taken)
    false = shutil.which("false")
    assert false is not None
    monkeypatch.setenv("RERUN_CLI_PATH", false)  # a "viewer" that exits at once
    with pytest.raises(ViewerError, match=r"^cannot start the viewer: the viewer exited with "
                                          "status 1"):
        open_live(_rec())


def test_a_headless_viewer_that_cannot_start_is_a_warning(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    false = shutil.which("false")
    assert false is not None
    monkeypatch.setenv("RERUN_CLI_PATH", false)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = open_live(_rec())  # no display: headless, said so
    assert out.viewer is None and out.client is None and not out.shown
    assert out.notes[0].startswith("no display") and len(out.warnings) == 1
    assert out.warnings[0].endswith("; tuning without a viewer (the time cursor is the last "
                                    "goto)")


def test_a_save_goes_to_the_file_or_names_it(tmp_path: Path) -> None:
    rec = _rec()
    out = open_live(rec, save=tmp_path / "new" / "tune.rrd")
    rec.log("x", rr.Scalars(1.0))
    close_live(rec, out.viewer)
    assert out.shown and out.notes == [f"no viewer: recording to {tmp_path / 'new' / 'tune.rrd'}"
                                       "; the time cursor is the last goto"]
    assert (tmp_path / "new" / "tune.rrd").stat().st_size > 0
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError, match="file"):
        open_live(_rec(), save=tmp_path / "file" / "tune.rrd")

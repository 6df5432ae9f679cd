"""``viewer.sinks.serve_recording``: a recording served from this process on a checked port.

Rerun's gRPC server sink only logs a port it cannot bind; these tests hold the port with a
real listening socket, as another program would."""

from __future__ import annotations

import socket
from collections.abc import Iterator

import pytest
import rerun as rr

from contact_viewer.errors import ViewerError
from contact_viewer.viewer.process import LOOPBACK, accepts
from contact_viewer.viewer.sinks import confirm_served, serve_recording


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

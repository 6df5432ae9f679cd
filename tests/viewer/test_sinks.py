"""``viewer.sinks``: a recording served from this process on a checked port
(``serve_recording``), and tune's routing (``open_live``).

Rerun's gRPC server sink only logs a port it cannot bind; these tests hold the port with a
real listening socket, as another program would."""

from __future__ import annotations

import os
import shutil
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from tree_rss import tree_rss_bytes

from contact_viewer.errors import OutputError, ViewerError
from contact_viewer.viewer.process import (
    LIVE_VIEWER_ENV,
    LOOPBACK,
    OWN_WINDOW_ARGS,
    ViewerProcess,
    accepts,
    vulkan_missing,
)
from contact_viewer.viewer.sinks import (
    close_live,
    companion_stream,
    confirm_served,
    live_viewer,
    open_live,
    serve_recording,
)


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


def test_a_viewer_with_its_own_window_keeps_no_server_history() -> None:
    """tune's windowed viewer and the one ``contact-viewer BAG`` spawns keep no copy for
    later viewers; a headless tune viewer keeps Rerun's default, for the viewer the user is
    told to connect to it."""
    windowed = live_viewer(headless=False).command()
    assert OWN_WINDOW_ARGS == ("--server-memory-limit", "0B")
    assert windowed[-2:] == list(OWN_WINDOW_ARGS)
    assert "--server-memory-limit" not in live_viewer(headless=True).command()
    for viewer in (live_viewer(headless=False), live_viewer(headless=True)):
        assert viewer.env == LIVE_VIEWER_ENV


_NO_VULKAN = vulkan_missing()


@pytest.mark.skipif(
    _NO_VULKAN is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot start: {_NO_VULKAN}",
)
def test_tunes_viewer_runs_without_the_compactor_and_keeps_the_whole_take() -> None:
    """The viewer ``open_live`` starts has the chunk store's compactor off (its environment,
    read from /proc), and every block sent reaches it: the timeline spans the first to the
    last time logged (the compactor's copies held 2.6 GB of a 30-min take's 7.6 GB)."""
    rec = _rec()
    out = open_live(rec, headless=True)
    try:
        assert out.viewer is not None and out.client is not None, out.warnings
        environ = Path(f"/proc/{out.viewer.pid}/environ").read_bytes().split(b"\0")
        assert LIVE_VIEWER_ENV == {"RERUN_CHUNK_MAX_BYTES": "0"}
        assert b"RERUN_CHUNK_MAX_BYTES=0" in environ
        for block in range(3):  # three send_columns blocks of 10 scalars, 0.1 s apart
            times = np.arange(block * 10, block * 10 + 10) * 0.1
            rec.send_columns("/x", indexes=[rr.TimeColumn("t", duration=times)],
                             columns=rr.Scalars.columns(scalars=times))
        rec.flush(timeout_sec=10.0)
        deadline = time.monotonic() + 20.0
        spans: list[tuple[int | None, int | None]] = []
        while time.monotonic() < deadline:
            state = out.client.get_state()
            spans = [(t.start, t.end) for r in state.recordings for t in r.timelines
                     if t.name == "t"]
            if spans == [(0, 2_900_000_000)]:
                break
            time.sleep(0.2)
        assert spans == [(0, 2_900_000_000)]
    finally:
        close_live(rec, out.viewer)


@pytest.mark.skipif(
    _NO_VULKAN is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot start: {_NO_VULKAN}",
)
def test_no_server_history_still_shows_everything_and_holds_one_copy() -> None:
    """Every block reaches the viewer's own store with ``OWN_WINDOW_ARGS`` (its timeline
    spans the first to the last time sent), and it holds about one copy of what was sent
    where Rerun's default server history holds two: 120 MiB of incompressible blobs cost at
    least half of that more with the history (106-116 MiB in runs on an idle machine; the
    RSS is read once it stops moving, as a loaded machine ingests later)."""
    blob = np.random.default_rng(0).integers(0, 256, 1 << 20, dtype=np.uint8)
    rss: dict[bool, float] = {}
    for own_window in (True, False):
        viewer = ViewerProcess(OWN_WINDOW_ARGS if own_window else (), headless=True,
                               env=LIVE_VIEWER_ENV).start()
        rec = rr.RecordingStream("contact-viewer-test", recording_id=f"history-{own_window}")
        try:
            assert viewer.client is not None and viewer.pid is not None
            rec.connect_grpc(viewer.url)
            for block in range(12):  # 12 blocks of 10 blobs of 1 MiB, 0.1 s apart
                times = np.arange(block * 10, block * 10 + 10) * 0.1
                rec.send_columns("/blob", indexes=[rr.TimeColumn("t", duration=times)],
                                 columns=rr.EncodedImage.columns(
                                     blob=[blob] * 10, media_type=["image/jpeg"] * 10))
            rec.flush(timeout_sec=30.0)
            deadline = time.monotonic() + 30.0
            spans: list[tuple[int | None, int | None]] = []
            while time.monotonic() < deadline:
                spans = [(t.start, t.end) for r in viewer.client.get_state().recordings
                         for t in r.timelines if t.name == "t"]
                if spans == [(0, 11_900_000_000)]:
                    break
                time.sleep(0.2)
            assert spans == [(0, 11_900_000_000)], (own_window, spans)
            rss[own_window] = _settled_rss_mib(viewer.pid)
        finally:
            rec.disconnect()
            viewer.close(force=True)
    assert rss[False] - rss[True] >= 60, rss


def _settled_rss_mib(pid: int, timeout_s: float = 15.0) -> float:
    """The process tree's RSS (MiB) once three readings 0.3 s apart agree within 2 MiB (or
    the last reading after ``timeout_s``)."""
    readings = [tree_rss_bytes(pid) / 2**20]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.3)
        readings.append(tree_rss_bytes(pid) / 2**20)
        last = readings[-3:]
        if len(last) == 3 and max(last) - min(last) <= 2.0:
            break
    return readings[-1]


@pytest.mark.skipif(
    _NO_VULKAN is not None and os.environ.get("CONTACT_VIEWER_REQUIRE_VIEWER") != "1",
    reason=f"headless viewer cannot start: {_NO_VULKAN}",
)
def test_a_companion_stream_logs_into_the_same_recording() -> None:
    """What tune's frames stream logs shows in the recording its session logs into: the
    viewer lists one recording, whose timeline spans both streams' times (0-1 s from the
    first, 2-3 s from the companion), with the URL open_live reports."""
    rec = _rec()
    out = open_live(rec, headless=True)
    try:
        assert out.viewer is not None and out.client is not None, out.warnings
        assert out.url == out.viewer.url
        companion = companion_stream(rec, out.url)
        for stream, entity, start in ((rec, "/lanes", 0.0), (companion, "/frames", 2.0)):
            times = start + np.arange(11) * 0.1
            stream.send_columns(entity, indexes=[rr.TimeColumn("t", duration=times)],
                                columns=rr.Scalars.columns(scalars=times))
            stream.flush(timeout_sec=10.0)
        companion.disconnect()
        deadline = time.monotonic() + 20.0
        seen: list[tuple[str, int | None, int | None]] = []
        while time.monotonic() < deadline:
            seen = [(str(r.store_id).rsplit(":", 1)[-1], t.start, t.end)
                    for r in out.client.get_state().recordings for t in r.timelines
                    if t.name == "t"]
            if seen == [(rec.get_recording_id(), 0, 3_000_000_000)]:
                break
            time.sleep(0.2)
        assert seen == [(rec.get_recording_id(), 0, 3_000_000_000)]
    finally:
        close_live(rec, out.viewer)

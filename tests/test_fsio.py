"""The one atomic write (contact_viewer/fsio.py): content, modes, failures, and a SIGKILL
in the middle of a write never leaving a partial file; the one check that an output can be
written (check_writable), leaving nothing behind; the one file digest (file_digest), equal to
the digests label files and training reports already store."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from contact_viewer.errors import ConfigError, ModelError, OutputError
from contact_viewer.fsio import (
    atomic_write_bytes,
    atomic_write_file,
    atomic_write_text,
    check_writable,
    file_digest,
    large_temp_folder,
)


def _strays(folder: Path) -> list[Path]:
    return sorted(folder.glob(".*.tmp"))


def test_writes_bytes_text_and_pieces(tmp_path: Path) -> None:
    assert atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01\xff") == tmp_path / "a.bin"
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01\xff"
    atomic_write_bytes(tmp_path / "b.bin", (bytes([i]) * 3 for i in range(4)))
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x00\x00\x01\x01\x01\x02\x02\x02\x03\x03\x03"
    atomic_write_text(tmp_path / "c.txt", "µs\nline 2\n")
    assert (tmp_path / "c.txt").read_bytes() == "µs\nline 2\n".encode()
    atomic_write_text(tmp_path / "d.txt", iter(["one,", "two\n"]))
    assert (tmp_path / "d.txt").read_text(encoding="utf-8") == "one,two\n"
    # The folder is created.
    atomic_write_text(tmp_path / "new" / "deeper" / "e.txt", "x")
    assert (tmp_path / "new" / "deeper" / "e.txt").read_text() == "x"
    assert _strays(tmp_path) == []


def test_mode_new_files_0644_existing_kept(tmp_path: Path) -> None:
    new = atomic_write_text(tmp_path / "new.txt", "a")
    assert new.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    kept = tmp_path / "kept.txt"
    kept.write_text("old")
    kept.chmod(0o600)
    atomic_write_text(kept, "new")
    assert kept.read_text() == "new"
    assert kept.stat().st_mode & 0o777 == 0o600


def test_library_writes_at_a_path(tmp_path: Path) -> None:
    target = tmp_path / "weights.bin"
    seen: list[Path] = []

    def write(tmp: Path) -> None:
        assert tmp.parent == tmp_path and tmp != target and tmp.exists()
        seen.append(tmp)
        tmp.write_bytes(b"weights")

    atomic_write_file(target, write)
    assert target.read_bytes() == b"weights"
    assert not seen[0].exists(), "the temporary file became the target"


def test_before_replace_sees_new_content_durable_and_old_target(tmp_path: Path) -> None:
    target = tmp_path / "labels.json"
    target.write_text("old")
    observed: list[tuple[str, list[str]]] = []

    def before() -> None:
        observed.append((target.read_text(), [p.read_text() for p in _strays(tmp_path)]))

    atomic_write_text(target, "new", before_replace=before)
    assert observed == [("old", ["new"])]
    assert target.read_text() == "new"


def test_failing_writer_leaves_target_and_no_stray(tmp_path: Path) -> None:
    target = tmp_path / "report.json"
    target.write_text("complete old report")

    def half_then_fail(tmp: Path) -> None:
        tmp.write_text("half of the new")
        raise RuntimeError("encoder failed")

    with pytest.raises(RuntimeError, match="encoder failed"):
        atomic_write_file(target, half_then_fail)
    assert target.read_text() == "complete old report"
    assert _strays(tmp_path) == []

    def before() -> None:
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError, match="No space left on device") as info:
        atomic_write_text(target, "new", before_replace=before)
    assert info.value.path == target and isinstance(info.value.__cause__, OSError)
    assert target.read_text() == "complete old report"
    assert _strays(tmp_path) == []


def test_unwritable_folder_is_one_error_naming_the_file(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    target = blocker / "sub" / "out.csv"
    with pytest.raises(OutputError) as info:
        atomic_write_text(target, "x")
    assert str(info.value).startswith(f"{target}: cannot be written")
    assert isinstance(info.value.__cause__, OSError)


@pytest.mark.parametrize("size", [0, 1, (1 << 20) - 1, 1 << 20, (3 << 20) + 7])
def test_file_digest_is_the_stored_blake2b_of_the_whole_file(tmp_path: Path, size: int) -> None:
    data = bytes(range(256)) * (size // 256) + bytes(range(size % 256))
    path = tmp_path / "noise.wav"
    path.write_bytes(data)
    # What label files' noise_ref and training.json's noise entries have always stored.
    stored = hashlib.blake2b(data, digest_size=16).hexdigest()
    assert file_digest(path, what="noise reference", error=ConfigError) == stored
    assert file_digest(str(path), what="noise reference", error=ConfigError) == stored


def test_file_digest_of_known_bytes_never_changes(tmp_path: Path) -> None:
    path = tmp_path / "hum.wav"
    path.write_bytes(b"contact-viewer noise reference\n")
    # Pinned: a label file written before this helper holds this value for these bytes.
    assert file_digest(path, what="noise reference",
                       error=ConfigError) == "193f55ac866dfa15110a4cf51156b2b1"
    path.write_bytes(b"contact-viewer noise reference!")
    assert file_digest(path, what="noise reference",
                       error=ConfigError) != "193f55ac866dfa15110a4cf51156b2b1"


@pytest.mark.parametrize("error", [ConfigError, ModelError])
def test_file_digest_of_an_unreadable_file_is_the_callers_error_naming_it(
        tmp_path: Path, error: type[ConfigError | ModelError]) -> None:
    missing = tmp_path / "missing.wav"
    with pytest.raises(error) as info:
        file_digest(missing, what="noise reference", error=error)
    assert type(info.value) is error and info.value.path == missing
    assert str(info.value) == f"{missing}: noise reference cannot be read: No such file or directory"
    assert isinstance(info.value.__cause__, FileNotFoundError)
    with pytest.raises(error, match="weights file cannot be read: Is a directory"):
        file_digest(tmp_path, what="weights file", error=error)


_WRITER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from contact_viewer.fsio import atomic_write_bytes
    target, size = Path(sys.argv[1]), int(sys.argv[2])
    k = 0
    print("ready", flush=True)
    while True:
        fill = b"ab"[k % 2:k % 2 + 1]
        atomic_write_bytes(target, (fill * (size // 16) for _ in range(16)))
        k += 1
""")


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")
def test_sigkill_mid_write_leaves_old_or_new_complete(tmp_path: Path) -> None:
    """A writer replaces a 4 MiB file over and over, in 16 pieces; killed at some moment, the
    target is always one complete version (all 'a' or all 'b', full length)."""
    size = 4 << 20
    target = tmp_path / "big.bin"
    target.write_bytes(b"a" * size)
    for delay in (0.05, 0.13, 0.31):
        child = subprocess.Popen([sys.executable, "-c", _WRITER, str(target), str(size)],
                                 stdout=subprocess.PIPE, env={**os.environ})
        assert child.stdout is not None and child.stdout.readline() == b"ready\n"
        time.sleep(delay)
        child.send_signal(signal.SIGKILL)
        child.wait()
        data = target.read_bytes()
        assert len(data) == size
        assert data in (b"a" * size, b"b" * size)


@pytest.mark.parametrize(("named", "folder", "why"), [
    ("/proc/cv-test/out", True, "cannot create the folder /proc/cv-test/out: "),
    ("/proc/cv-test/t.rrd", False, "cannot create the folder /proc/cv-test: "),
    ("{tmp}/a_file/sub/m", True, "{tmp}/a_file is a file, not a folder"),
    ("{tmp}/a_file/t.rrd", False, "{tmp}/a_file is a file, not a folder"),
    ("{tmp}/a_file", True, "it is a file, not a folder"),
    ("{tmp}", False, "it is a folder, not a file"),
])
def test_check_writable_names_the_output_and_why(named: str, folder: bool, why: str,
                                                 tmp_path: Path) -> None:
    if named.startswith("/proc") and not Path("/proc/self").exists():
        pytest.skip("no /proc")
    (tmp_path / "a_file").write_text("x")
    path = Path(named.format(tmp=tmp_path))
    with pytest.raises(OutputError) as info:
        check_writable(path, folder=folder)
    assert info.value.path == path and info.value.exit_code == 2
    assert info.value.message.startswith("cannot be written: " + why.format(tmp=tmp_path))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root writes into a read-only folder")
def test_check_writable_refuses_a_read_only_folder(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for path, folder in ((ro, True), (ro / "sub", True), (ro / "x.csv", False)):
            with pytest.raises(OutputError, match="Permission denied"):
                check_writable(path, folder=folder)
    finally:
        ro.chmod(0o755)


def test_check_writable_creates_and_leaves_nothing(tmp_path: Path) -> None:
    for path, folder in ((tmp_path / "new" / "deeper", True), (tmp_path / "n2" / "x.rrd", False),
                         (tmp_path, True), (tmp_path / "x.csv", False)):
        assert check_writable(path, folder=folder) == path
    assert list(tmp_path.iterdir()) == []  # no folder made, no probe left


def test_large_temporary_files_go_under_tmpdir_else_on_disk_in_var_tmp(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The folder the user chose, else /var/tmp (on disk; /tmp is often RAM)."""
    import tempfile

    for name in ("TMPDIR", "TEMP", "TMP"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)  # tempfile reads TMPDIR afresh
    assert large_temp_folder() == tmp_path
    monkeypatch.delenv("TMPDIR")
    monkeypatch.setattr(tempfile, "tempdir", None)
    var_tmp = Path("/var/tmp")
    if var_tmp.is_dir() and os.access(var_tmp, os.W_OK | os.X_OK):
        assert large_temp_folder() == var_tmp
    else:
        assert large_temp_folder() == Path(tempfile.gettempdir())

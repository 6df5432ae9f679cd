"""Atomic file writes: the one place the package replaces a file (bottom floor: imports errors),
:func:`check_writable`, the one check that an output can be written, made before the work, and
:func:`file_digest`, the one content hash of a whole file (noise WAVs, model weights).

Every file the package writes as a whole (label files, the dataset manifest, model config and
weights, training and evaluation reports, the feature cache, saved layouts) goes through
:func:`atomic_write_bytes`, :func:`atomic_write_text` or :func:`atomic_write_file`. Each writes
a new hidden file in the target's folder (``.NAME.XXXX.tmp``), flushes and fsyncs it, gives it
the target's permissions (an existing file's mode, else 0644), renames it onto the target with
one ``os.replace`` (atomic on POSIX and Windows) and fsyncs the folder. A crash, a SIGKILL or a
power cut at any point leaves the target holding the complete old content or the complete new
one (at worst a stray ``.NAME.*.tmp`` beside it); an error removes the temporary file.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from contact_viewer.errors import ContactViewerError, OutputError

__all__ = ["atomic_write_bytes", "atomic_write_file", "atomic_write_text", "check_writable",
           "file_digest", "fsync_dir", "large_temp_folder"]

#: Mode of a new file (mkstemp creates 0600; outputs are shared like the bags they come from).
NEW_FILE_MODE = 0o644


def atomic_write_bytes(path: Path | str, data: bytes | Iterable[bytes], *,
                       before_replace: Callable[[], None] | None = None) -> Path:
    """Replace ``path`` with ``data`` (bytes, or pieces written in turn) in one rename.

    ``before_replace`` runs after the new content is durable and before the rename (the label
    store keeps its backup there). Returns ``path``. Raises OutputError naming the file.
    """
    def write(tmp: Path) -> None:
        with tmp.open("wb") as f:
            for piece in [data] if isinstance(data, bytes | bytearray | memoryview) else data:
                f.write(piece)

    return atomic_write_file(path, write, before_replace=before_replace)


def atomic_write_text(path: Path | str, text: str | Iterable[str], *,
                      before_replace: Callable[[], None] | None = None) -> Path:
    """Replace ``path`` with UTF-8 ``text`` (a string, or pieces streamed in turn), ``\\n``
    line ends kept as given. See :func:`atomic_write_bytes`."""
    def write(tmp: Path) -> None:
        with tmp.open("w", encoding="utf-8", newline="\n") as f:
            for piece in [text] if isinstance(text, str) else text:
                f.write(piece)

    return atomic_write_file(path, write, before_replace=before_replace)


def atomic_write_file(path: Path | str, write: Callable[[Path], None], *,
                      before_replace: Callable[[], None] | None = None,
                      set_mode: bool = True) -> Path:
    """Replace ``path`` with the file ``write(tmp)`` writes at ``tmp`` (an empty file in the
    same folder; for libraries that write to a path: safetensors, Rerun blueprints).

    ``set_mode=False`` keeps the mode ``write`` gave the file (a hard link ``write`` made
    shares its mode with the file it links to, which must not change).

    The folder is created. Returns ``path``. Raises OutputError naming the file when the folder
    or the file cannot be written; an exception from ``write`` or ``before_replace`` that is
    not an OSError propagates unchanged (the temporary file is removed either way).
    """
    path = Path(path)
    folder = path.parent
    tmp = _new_file_in(_make_folder(folder, path), f".{path.name}.", path)
    replaced = False
    try:
        write(tmp)
        # Without fsync a power cut after the rename can leave a renamed but empty file.
        with tmp.open("rb+") as f:
            os.fsync(f.fileno())
        if set_mode:
            tmp.chmod(path.stat().st_mode & 0o777 if path.exists() else NEW_FILE_MODE)
        if before_replace is not None:
            before_replace()
        # The one step that changes what `path` holds.
        tmp.replace(path)
        replaced = True
    except OSError as err:
        raise OutputError(f"cannot be written: {err.strerror or err}", path=path) from err
    finally:
        if not replaced:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
    fsync_dir(folder)
    return path


def file_digest(path: Path | str, *, what: str, error: type[ContactViewerError]) -> str:
    """Hex BLAKE2b-128 (16-byte digest, 32 hex characters) of the whole file's bytes, read in
    1 MiB pieces; equal to ``hashlib.blake2b(data, digest_size=16).hexdigest()`` (label files
    and ``training.json`` store it, so it must not change).

    ``what`` names the file in the message (``noise reference``), ``error`` is the error kind
    of the caller (ConfigError for a file a setting names, ModelError for model weights): a
    file that cannot be read raises ``error("WHAT cannot be read: WHY", path=path)``.
    """
    h = hashlib.blake2b(digest_size=16)
    try:
        with Path(path).open("rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError as err:
        raise error(f"{what} cannot be read: {err.strerror or err}", path=path) from err
    return h.hexdigest()


def check_writable(path: Path | str, *, folder: bool = False) -> Path:
    """Raise OutputError naming ``path`` unless the command can write it; call it before the
    work, so that a bad output path costs nothing. Nothing is left behind.

    ``folder``: ``path`` is a folder the command writes files into (``dataset --out``, a label
    folder, a cache), else a file it writes or replaces. A hidden probe is made and removed
    where the write will happen: a file in that folder when it exists, else a folder in its
    nearest existing parent (the folders are created when the output is written). That is
    the one test that holds for every reason (no permission, a read-only file system,
    ``/proc``, a file where a folder must be; ``os.access`` says yes to root for all of
    them). An existing ``path`` must be a folder (``folder``) or a file (not ``folder``).
    Returns ``path``.
    """
    path = Path(path)
    if folder and path.exists() and not path.is_dir():
        raise OutputError("cannot be written: it is a file, not a folder", path=path)
    if not folder and path.is_dir():
        raise OutputError("cannot be written: it is a folder, not a file", path=path)
    where = path if folder else path.parent
    above = next(p for p in (where, *where.parents) if p.exists() or p.is_symlink())
    if not above.is_dir():
        kind = "a file" if above.is_file() else "no folder"
        raise OutputError(f"cannot be written: {above} is {kind}, not a folder", path=path)
    try:
        if above == where:
            _new_file_in(where, ".cv-probe-", path).unlink()
        else:
            Path(tempfile.mkdtemp(prefix=".cv-probe-", dir=above)).rmdir()
    except OSError as err:
        why = err.strerror or str(err)
        if above != where:
            why = f"cannot create the folder {where}: {why}"
        raise OutputError(f"cannot be written: {why}", path=path) from err
    return path


def _make_folder(folder: Path, named: Path) -> Path:
    """``folder`` created with its parents; OutputError naming the output ``named`` and why
    (a file in the way, or the error creating it)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        above = next((p for p in (folder, *folder.parents) if p.exists()), None)
        if above is not None and not above.is_dir():
            why = f"{above} is a file, not a folder"
        else:
            why = f"cannot create the folder {folder}: {err.strerror or err}"
        raise OutputError(f"cannot be written: {why}", path=named) from err
    return folder


def _new_file_in(folder: Path, prefix: str, named: Path) -> Path:
    """A new, empty file in ``folder`` (mkstemp); OutputError naming ``named`` if it cannot
    be made."""
    try:
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=folder)
        os.close(fd)
    except OSError as err:
        raise OutputError(f"cannot be written: {err.strerror or err}", path=named) from err
    return Path(name)


def fsync_dir(folder: Path) -> None:
    """Make the renames in ``folder`` durable (POSIX; a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def large_temp_folder() -> Path:
    """The folder for large temporary files (a damaged bag's recovered copy, the mel
    spectrogram's columns set aside): the temporary folder the user chose (``TMPDIR``, else
    ``TEMP`` / ``TMP``: the one :func:`tempfile.gettempdir` takes), else ``/var/tmp`` where
    it is a writable folder: meant for large temporary files and on disk (FHS; systemd's
    file-hierarchy), where ``/tmp`` is often RAM (tmpfs, Debian's default since 13); else
    the system's temporary folder."""
    if any(os.environ.get(name) for name in ("TMPDIR", "TEMP", "TMP")):
        return Path(tempfile.gettempdir())
    var_tmp = Path("/var/tmp")
    if os.name == "posix" and var_tmp.is_dir() and os.access(var_tmp, os.W_OK | os.X_OK):
        return var_tmp
    return Path(tempfile.gettempdir())

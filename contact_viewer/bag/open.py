"""Opening a bag with rosbags, with clear errors and recovery of damaged ROS 1 bags."""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from contact_viewer.bag.discover import bag_stem, bag_suffix, is_ros2_folder
from contact_viewer.bag.sniff import bag_storage
from contact_viewer.errors import BagError, OutputError
from contact_viewer.fsio import large_temp_folder

#: Free space a recovered copy needs beyond the damaged bag's size, bytes: its new index
#: (~150 bytes a message) and bz2 chunks written again as lz4 (somewhat larger).
RECOVERY_MARGIN_BYTES = 64 * 1024 * 1024


@dataclass
class OpenedBag:
    """An open rosbags AnyReader plus what opening it noticed.

    Attributes:
        path: the bag the user named.
        reader: the open ``rosbags.highlevel.AnyReader``.
        warnings: e.g. that the bag was damaged and what was recovered.
        recovered_from: the temporary, re-indexed copy read instead of ``path``, if any.
    """

    path: Path
    reader: object  # rosbags.highlevel.AnyReader; typed loosely to keep rosbags import lazy
    warnings: list[str] = field(default_factory=list)
    recovered_from: Path | None = None


def check_path(path: Path) -> str | None:
    """Raise BagError if ``path`` cannot be a bag: missing, empty, a folder that is no ROS 2
    bag, or a file whose content is no bag's (``bag.sniff``: a compressed file, another
    format, random bytes; an unsupported ROS 1 version).

    Returns the suffix rosbags reads a file as (``.bag``, ``.mcap``, ``.db3``, from its
    content whatever its name), or None for a ROS 2 bag folder.
    """
    if not path.exists():
        raise BagError("no such file or folder", path=path)
    if path.is_dir():
        if not is_ros2_folder(path):
            raise BagError("not a ROS 2 bag folder (it has no metadata.yaml); to open the bags "
                           "inside it, name the folder to contact-viewer, info or segment",
                           path=path)
        return None
    if path.stat().st_size == 0:
        raise BagError("file is empty", path=path)
    return bag_storage(path)


def _as_rosbags_reads_it(path: Path, storage: str | None, stack: contextlib.ExitStack) -> Path:
    """``path``, or a link to it that rosbags reads as what it is.

    rosbags tells ROS 1 from ROS 2 by an exact, lower-case ``.bag`` suffix and picks a ROS 2
    storage by the exact suffix, so a file whose suffix is not ``storage`` (the one its
    content calls for: ``RUN.BAG``, ``take.MCAP``, an MCAP file named ``x.bag`` or with no
    suffix) and a ROS 2 folder named ``x.bag`` get a symbolic link with the suffix it
    expects, in a temporary folder (the file itself is not copied).
    """
    if path.is_dir():
        if bag_suffix(path) != ".bag":
            return path
        name = path.name[: -len(path.suffix)] or "bag"
    elif storage is None or path.suffix == storage:
        return path
    else:
        name = (bag_stem(path) or "bag") + storage
    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="cv-bag-")))
    link = tmp / name
    link.symlink_to(path.resolve(), target_is_directory=path.is_dir())
    return link


def _storage_opens(path: Path, ros1: bool) -> bool:
    """Whether the storage reader alone (no message types) opens ``path``: when it does, an
    AnyReader failure lies in the message definitions. AnyReader re-raises every reader and
    type-system error as AnyReaderError without its cause, so the storage reader's own
    exception class is what tells the two apart."""
    if ros1:
        from rosbags.rosbag1 import Reader as Ros1Reader
        from rosbags.rosbag1 import ReaderError as Ros1ReaderError

        try:
            with Ros1Reader(path):
                return True
        except Ros1ReaderError:
            return False
    from rosbags.rosbag2 import Reader as Ros2Reader
    from rosbags.rosbag2 import ReaderError as Ros2ReaderError

    try:
        with Ros2Reader(path):
            return True
    except Ros2ReaderError:
        return False


@contextlib.contextmanager
def open_bag(path: Path) -> Iterator[OpenedBag]:
    """Open ``path`` (ROS 1 .bag, ROS 2 folder, .mcap, .db3) for reading.

    A truncated or unindexed ROS 1 bag is recovered chunk by chunk into a temporary copy
    (in :func:`recovery_folder`, its free space checked first), with a warning saying what
    was kept. Raises BagError naming the file and the problem, OutputError when the copy
    has no room (naming the folder and the sizes).
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    from contact_viewer.bag.msgdefs import typestore_with_audio

    path = Path(path)
    storage = check_path(path)
    warnings: list[str] = []
    # ROS 1 bags embed their definitions; only ROS 2 needs a store (importing one costs ~0.13 s).
    ros1 = storage == ".bag"
    store = None if ros1 else typestore_with_audio(2)
    with contextlib.ExitStack() as stack:
        readable = _as_rosbags_reads_it(path, storage, stack)
        recovered: Path | None = None
        failure: str | None = None
        try:
            reader = AnyReader([readable], default_typestore=store)  # ROS 2 reads metadata here
            _open(reader, ros1)
        except AnyReaderError as err:
            failure = str(err)
            if _storage_opens(readable, ros1):
                raise BagError(f"a message definition in the bag is broken: {failure}",
                               path=path) from err
            if not ros1:  # only ROS 1 bags are recovered
                raise BagError(failure, path=path) from err
        except OSError as err:  # e.g. no permission to read it
            raise BagError(f"cannot be read: {err.strerror or err}", path=path) from err
        if failure is not None:
            from contact_viewer.bag.recovery import recover_ros1

            folder = recovery_folder()
            check_room(folder, path.stat().st_size + RECOVERY_MARGIN_BYTES, path)
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="cv-recover-",
                                                                       dir=folder)))
            recovered = tmp / ((bag_stem(path) or "bag") + ".bag")
            try:
                report = recover_ros1(path, recovered)
            except OSError as err:  # e.g. the disk filled up after all
                raise OutputError(f"cannot write the recovered copy of {path}: "
                                  f"{err.strerror or err}", path=folder) from err
            warnings.append(f"{path}: bag is damaged ({failure.rstrip('.')}); {report.summary()}")
            reader = AnyReader([recovered])
            try:
                _open(reader, ros1)
            except AnyReaderError as err:
                raise BagError(f"bag is damaged and could not be recovered: {err}",
                               path=path) from err
        stack.callback(reader.close)
        yield OpenedBag(path=path, reader=reader, warnings=warnings, recovered_from=recovered)


def _open(reader: Any, ros1: bool) -> None:
    """Open an AnyReader; a ROS 1 bag's index is read into arrays (``bag.compact_index``:
    ~150 MB less an hour, and opened in a tenth of the time)."""
    if not ros1:
        reader.open()
        return
    from contact_viewer.bag.compact_index import compact_index, read_index_as_arrays

    for storage_reader in reader.readers:
        read_index_as_arrays(storage_reader)
    reader.open()
    for storage_reader in reader.readers:
        compact_index(storage_reader)
    # AnyReader's list is its readers' (rosbags' own ``_open``), now with their counts.
    reader.connections = [c for r in reader.readers for c in r.connections]


def recovery_folder() -> Path:
    """The folder a damaged bag's recovered copy is written in (the copy is as big as the
    bag, and removed once the bag is closed): :func:`contact_viewer.fsio.large_temp_folder`.
    Not beside the bag: bag folders are often read-only, and a copy left there by a killed
    process would be found as one more bag."""
    return large_temp_folder()


def room_problem(need_bytes: int, free_bytes: int) -> str | None:
    """Why a copy of ``need_bytes`` does not fit in ``free_bytes`` (bytes), or None if it does."""
    from contact_viewer.bag.recovery import format_bytes

    if free_bytes >= need_bytes:
        return None
    return f"{format_bytes(need_bytes)} needed, {format_bytes(free_bytes)} free"


def check_room(folder: Path, need_bytes: int, bag: Path) -> None:
    """Raise OutputError naming ``folder`` and the sizes unless ``need_bytes`` fit there."""
    problem = room_problem(need_bytes, shutil.disk_usage(folder).free)
    if problem is not None:
        raise OutputError(f"not enough free space for the recovered copy of the damaged bag "
                          f"{bag}: {problem}; set TMPDIR to a folder with more room",
                          path=folder)

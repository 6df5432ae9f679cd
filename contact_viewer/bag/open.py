"""Opening a bag with rosbags, with clear errors and recovery of damaged ROS 1 bags."""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from contact_viewer.bag.discover import bag_suffix, is_ros1_bag, is_ros2_folder
from contact_viewer.errors import BagError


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


def check_path(path: Path) -> None:
    """Raise BagError if ``path`` cannot be a bag (missing, empty, wrong kind of file)."""
    if not path.exists():
        raise BagError("no such file or folder", path=path)
    if path.is_dir():
        if not is_ros2_folder(path):
            raise BagError("not a ROS 2 bag folder (it has no metadata.yaml); to open the bags "
                           "inside it, name the folder to contact-viewer, info or segment",
                           path=path)
        return
    if path.stat().st_size == 0:
        raise BagError("file is empty", path=path)
    if bag_suffix(path) is None:
        raise BagError(f"not a bag: expected a .bag, .mcap or .db3 file or a ROS 2 bag folder, "
                       f"got {path.suffix or 'no suffix'}", path=path)


def _as_rosbags_reads_it(path: Path, stack: contextlib.ExitStack) -> Path:
    """``path``, or a link to it that rosbags reads as what it is.

    rosbags tells ROS 1 from ROS 2 by an exact, lower-case ``.bag`` suffix and picks a ROS 2
    storage by the exact suffix, so ``RUN.BAG`` and ``take.MCAP`` (and a ROS 2 folder named
    ``x.bag``) get a symbolic link with the suffix it expects, in a temporary folder.
    """
    suffix = bag_suffix(path)
    if path.is_dir():
        if suffix != ".bag":
            return path
        name = path.name[: -len(path.suffix)] or "bag"
    elif suffix is None or path.suffix == suffix:
        return path
    else:
        name = path.name[: -len(path.suffix)] + suffix
    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="cv-bag-")))
    link = tmp / name
    link.symlink_to(path.resolve(), target_is_directory=path.is_dir())
    return link


def _describe(message: str) -> str:
    lowered = message.lower()
    if "magic" in lowered:
        return "not a bag (its first bytes are not a ROS bag header)"
    if "hash" in lowered or "md5" in lowered or "definition" in lowered or "parse" in lowered:
        return f"a message definition in the bag is broken: {message}"
    return message


@contextlib.contextmanager
def open_bag(path: Path) -> Iterator[OpenedBag]:
    """Open ``path`` (ROS 1 .bag, ROS 2 folder, .mcap, .db3) for reading.

    A truncated or unindexed ROS 1 bag is recovered chunk by chunk into a temporary copy,
    with a warning saying what was kept. Raises BagError naming the file and the problem.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    from contact_viewer.bag.msgdefs import typestore_with_audio

    path = Path(path)
    check_path(path)
    warnings: list[str] = []
    # ROS 1 bags embed their definitions; only ROS 2 needs a store (importing one costs ~0.13 s).
    ros1 = is_ros1_bag(path)
    store = None if ros1 else typestore_with_audio(2)
    with contextlib.ExitStack() as stack:
        reader = AnyReader([_as_rosbags_reads_it(path, stack)], default_typestore=store)
        recovered: Path | None = None
        failure: str | None = None
        try:
            reader.open()
        except AnyReaderError as err:
            failure = str(err)
            damaged = "index" in failure.lower()
            if not ros1 or not damaged:
                raise BagError(_describe(failure), path=path) from err
        if failure is not None:
            from contact_viewer.bag.recovery import recover_ros1

            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="cv-recover-")))
            recovered = tmp / (path.name[: -len(path.suffix)] + ".bag")
            report = recover_ros1(path, recovered)
            warnings.append(f"{path}: bag is damaged ({failure.rstrip('.')}); {report.summary()}")
            reader = AnyReader([recovered])
            try:
                reader.open()
            except AnyReaderError as err:
                raise BagError(f"bag is damaged and could not be recovered: {err}",
                               path=path) from err
        stack.callback(reader.close)
        yield OpenedBag(path=path, reader=reader, warnings=warnings, recovered_from=recovered)

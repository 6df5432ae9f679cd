"""What a file is, from its first bytes: the one place a bag file's content is recognised.

A bag file is read as what its content says, whatever its name: a ROS 1 bag starts with its
version line ``#ROSBAG V2.0\\n``, an MCAP file with ``\\x89MCAP0\\r\\n``, a ROS 2 SQLite
storage file with ``SQLite format 3\\0``. Any other file is named for what it is where that
is known (gzip, bz2, xz, zstd, zip, ... or another common format), so the message can say
what to do (``x.bag: a gzip file, not a bag: decompress it first``). Every command checks a
named bag with :func:`bag_storage` (through ``bag.open.check_path``) before reading it.
"""

from __future__ import annotations

import re
from pathlib import Path

from contact_viewer.bag.discover import bag_suffix
from contact_viewer.errors import BagError

__all__ = ["HEAD_BYTES", "bag_storage", "not_a_bag"]

#: How many bytes are read to recognise a file (a tar header's magic sits at byte 257).
HEAD_BYTES = 512

#: First bytes of each kind of bag file -> the suffix rosbags needs to read it as such.
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
ROS1_MAGIC = re.compile(rb"#ROSBAG V(\d+)\.(\d+)\n")

#: Compressed and archive files (what to do: decompress or unpack), by their first bytes.
_COMPRESSED: tuple[tuple[bytes, str], ...] = (
    (b"\x1f\x8b", "gzip"),
    (b"BZh", "bz2"),
    (b"\xfd7zXZ\x00", "xz"),
    (b"\x28\xb5\x2f\xfd", "zstd"),
    (b"\x04\x22\x4d\x18", "lz4"),
    (b"PK\x03\x04", "zip"),
    (b"PK\x05\x06", "zip"),
    (b"7z\xbc\xaf\x27\x1c", "7z"),
    (b"Rar!\x1a\x07", "rar"),
)
#: Other common formats someone may name by mistake, by their first bytes.
_OTHER: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "PNG image"),
    (b"\xff\xd8\xff", "JPEG image"),
    (b"%PDF", "PDF document"),
    (b"RIFF", "RIFF (WAV/AVI) file"),
    (b"\x89HDF\r\n\x1a\n", "HDF5 file"),
    (b"\x7fELF", "ELF executable"),
    (b"\x93NUMPY", "NumPy array file"),
)


def _head(path: Path) -> bytes:
    try:
        with path.open("rb") as f:
            return f.read(HEAD_BYTES)
    except OSError as err:  # e.g. no permission to read it
        raise BagError(f"cannot be read: {err.strerror or err}", path=path) from err


def _other_format(head: bytes) -> str | None:
    """The name of a known non-bag format ``head`` starts with, or None."""
    for magic, name in _COMPRESSED:
        if head.startswith(magic):
            return name
    if len(head) >= 262 and head[257:262] == b"ustar":
        return "tar"
    for magic, name in _OTHER:
        if head.startswith(magic):
            return name
    return None


def _a(word: str) -> str:
    return "an" if word[0].lower() in "aeiox" or word.startswith(("HDF", "ELF", "RIFF")) \
        else "a"


def not_a_bag(path: Path, head: bytes) -> str:
    """The message for a file whose first bytes ``head`` are no bag's, saying what it is
    where that is known and what its name promised."""
    other = _other_format(head)
    if other is not None:
        if any(other == name for _, name in _COMPRESSED) or other == "tar":
            verb = "unpack" if other in {"zip", "tar", "7z", "rar"} else "decompress"
            return f"{_a(other)} {other} file, not a bag: {verb} it first"
        return f"{_a(other)} {other}, not a bag"
    expected = {".bag": "a ROS bag", ".mcap": "an MCAP", ".db3": "an SQLite database"}
    suffix = bag_suffix(path)
    if suffix is not None:
        return f"not a bag (its first bytes are not {expected[suffix]} header)"
    return (f"not a bag: expected a ROS 1 .bag, .mcap or .db3 file or a ROS 2 bag folder, got "
            f"{path.suffix or 'no suffix'} and its first bytes are no bag's")


def bag_storage(path: Path) -> str:
    """The suffix rosbags reads the bag file ``path`` as: ``.bag`` (ROS 1), ``.mcap`` or
    ``.db3`` (ROS 2 storage), from its content whatever its name.

    Raises:
        BagError: the file cannot be read, or is no bag (the message says what it is where
            known), or is a ROS 1 bag of an unsupported version.
    """
    head = _head(path)
    version = ROS1_MAGIC.match(head)
    if version is not None:
        major, minor = int(version[1]), int(version[2])
        if (major, minor) != (2, 0):
            raise BagError(f"ROS bag format V{major}.{minor} (version {major * 100 + minor}) "
                           "is not supported; only V2.0 bags are", path=path)
        return ".bag"
    if head.startswith(MCAP_MAGIC):
        return ".mcap"
    if head.startswith(SQLITE_MAGIC):
        return ".db3"
    raise BagError(not_a_bag(path, head), path=path)

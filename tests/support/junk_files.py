"""Files named like bags that are none: random bytes, compressed copies of a bag's start
(gzip, bz2, xz, zstd, zip) and another format (PNG), each with the line that must name it."""

from __future__ import annotations

import bz2
import gzip
import io
import lzma
import random
import zipfile
from pathlib import Path

#: The kinds :func:`junk_files` writes.
JUNK_KINDS = ("random", "gzip", "bz2", "xz", "zstd", "zip", "png")


def zstd_frame(data: bytes) -> bytes:
    """A real zstd frame holding ``data`` (< 256 bytes) as one raw block, as RFC 8878 lays
    it out: magic, a single-segment header with a 1-byte content size, the block header."""
    assert len(data) < 256
    return (b"\x28\xb5\x2f\xfd" + b"\x20" + bytes([len(data)])
            + ((len(data) << 3) | 1).to_bytes(3, "little") + data)


def zipped(data: bytes) -> bytes:
    """A zip archive holding ``data`` as one member."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("synthetic_leaf1.bag", data)
    return buf.getvalue()


def junk_file(kind: str, src: Path, folder: Path) -> tuple[Path, str]:
    """``folder/<kind>_leaf1.bag``, no bag, made from the start of the bag ``src``; returns it
    and what the one line about it must say after the file's name."""
    head = src.read_bytes()[:4096]
    rng = random.Random(7)
    contents = {
        "random": (bytes(rng.randrange(256) for _ in range(4096)),
                   "not a bag (its first bytes are not a ROS bag header)"),
        "gzip": (gzip.compress(head), "a gzip file, not a bag: decompress it first"),
        "bz2": (bz2.compress(head), "a bz2 file, not a bag: decompress it first"),
        "xz": (lzma.compress(head), "an xz file, not a bag: decompress it first"),
        "zstd": (zstd_frame(head[:200]), "a zstd file, not a bag: decompress it first"),
        "zip": (zipped(head), "a zip file, not a bag: unpack it first"),
        "png": (b"\x89PNG\r\n\x1a\n" + bytes(200), "a PNG image, not a bag"),
    }
    data, said = contents[kind]
    path = folder / f"{kind}_leaf1.bag"
    path.write_bytes(data)
    return path, said

"""A cheap, stable identity for a bag file."""

from __future__ import annotations

import hashlib
import uuid
from dataclasses import dataclass
from pathlib import Path

from contact_viewer.bag.discover import is_storage_file

_SAMPLE_BYTES = 1 << 20  # 1 MiB from the head, the middle and the tail


@dataclass(frozen=True)
class Fingerprint:
    """Size in bytes and a BLAKE2b hash of three 1 MiB samples (head, middle, tail).

    Hashing a whole 416 MB bag costs 1.3 s here; the samples cost 9 ms and still change with
    any re-recording, re-indexing or truncation (the index sits at the tail). For a ROS 2
    folder the largest storage file is used.
    """

    size: int
    sha: str

    def to_dict(self) -> dict[str, object]:
        return {"size": self.size, "blake2b_sampled": self.sha}

    @property
    def recording_id(self) -> str:
        """A Rerun recording id that is the same every time this bag is opened."""
        return str(uuid.uuid5(uuid.NAMESPACE_URL, f"contact-viewer:{self.size}:{self.sha}"))


def storage_file(path: Path) -> Path:
    """The file holding a bag's data (the largest .mcap/.db3 inside a ROS 2 folder)."""
    if path.is_dir():
        files = [p for p in path.iterdir() if is_storage_file(p)]
        if files:
            return max(files, key=lambda p: p.stat().st_size)
    return path


def fingerprint(path: Path) -> Fingerprint:
    """Fingerprint of the bag at ``path`` (file, or ROS 2 folder)."""
    data = storage_file(path)
    size = data.stat().st_size
    digest = hashlib.blake2b(digest_size=16)
    with data.open("rb") as f:
        for offset in (0, max(0, size // 2 - _SAMPLE_BYTES // 2), max(0, size - _SAMPLE_BYTES)):
            f.seek(offset)
            digest.update(f.read(_SAMPLE_BYTES))
    return Fingerprint(size=size, sha=digest.hexdigest())

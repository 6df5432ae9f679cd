"""What is known of each bag without decoding it: a small JSON cache keyed by fingerprint.

The dataset page (``annotate DIR``) shows hundreds of bags at once and must not read any of
them. What it cannot take from the label files it takes from here: ``segment`` records each
bag's warnings, force/audio disagreement and the reading of its audio as it segments it, and
the page records a bag's duration from its index the first time it lists a bag with no label
file. A bag is known by its fingerprint (``bag.fingerprint``: a re-recorded bag is another
bag); the fingerprint itself is remembered by path, size and modification time, so listing
300 bags hashes none of them twice.

The file is ``.summaries.json`` in the labels folder (``--labels-dir``, else the default
labels folder), written atomically (``fsio``); one that cannot be read is a cache miss,
never an error (it is rebuilt)::

    {"version": 1,
     "files": {"/data/a.bag": {"size": 1234, "mtime_ns": 1700000000000000000,
                               "fingerprint": {"size": 1234, "blake2b_sampled": "9f2c..."}}},
     "bags": {"1234:9f2c...": {"duration_s": 5.0, "warnings": [], "disagreement_s": 0.12,
                               "reading": {...}}}}
"""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from contact_viewer.bag.fingerprint import Fingerprint, fingerprint, storage_file
from contact_viewer.errors import OutputError
from contact_viewer.fsio import atomic_write_text
from contact_viewer.labels.store import default_labels_dir

#: Bumped when an entry's meaning changes: a file of another version is ignored.
CACHE_VERSION = 1
#: The cache's file name in the labels folder.
CACHE_NAME = ".summaries.json"


def cache_path(labels_dir: Path | None) -> Path:
    """Where the cache of bags whose labels go to ``labels_dir`` is kept."""
    return (labels_dir if labels_dir is not None else default_labels_dir()) / CACHE_NAME


def bag_key(fp: Fingerprint | Mapping[str, Any]) -> str:
    """The cache's key of a fingerprint (``size:hash``)."""
    if isinstance(fp, Fingerprint):
        return f"{fp.size}:{fp.sha}"
    return f"{fp['size']}:{fp['blake2b_sampled']}"


class SummaryCache:
    """The cache file, read once; :meth:`save` writes it back with what was added.

    Args:
        path: the cache file (see :func:`cache_path`).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._files: dict[str, dict[str, Any]] = {}
        self._bags: dict[str, dict[str, Any]] = {}
        self._dirty = False
        self._read_into(self._files, self._bags)

    def _read_into(self, files: dict[str, dict[str, Any]], bags: dict[str, dict[str, Any]]
                   ) -> None:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        if not isinstance(data, dict) or data.get("version") != CACHE_VERSION:
            return
        for target, key in ((files, "files"), (bags, "bags")):
            value = data.get(key)
            if isinstance(value, dict):
                target.update({k: v for k, v in value.items() if isinstance(v, dict)})

    def fingerprint(self, bag: Path) -> Fingerprint:
        """``bag``'s fingerprint, hashed only when its size or modification time changed.

        Raises:
            OSError: the bag cannot be read.
        """
        data = storage_file(Path(bag))
        stat = data.stat()
        key = str(Path(bag).resolve())
        with self._lock:
            known = self._files.get(key)
        if known and known.get("size") == stat.st_size and known.get("mtime_ns") == \
                stat.st_mtime_ns and isinstance(known.get("fingerprint"), dict):
            fp = known["fingerprint"]
            with contextlib.suppress(KeyError, TypeError):
                return Fingerprint(size=int(fp["size"]), sha=str(fp["blake2b_sampled"]))
        fp_now = fingerprint(Path(bag))
        with self._lock:
            self._files[key] = {"size": stat.st_size, "mtime_ns": stat.st_mtime_ns,
                                "fingerprint": fp_now.to_dict()}
            self._dirty = True
        return fp_now

    def get(self, fp: Fingerprint | Mapping[str, Any]) -> dict[str, Any]:
        """What is known of the bag (a copy; empty when nothing)."""
        with self._lock:
            return dict(self._bags.get(bag_key(fp), {}))

    def put(self, fp: Fingerprint | Mapping[str, Any], **fields: Any) -> None:
        """Add or replace ``fields`` of the bag's entry (JSON values)."""
        with self._lock:
            entry = self._bags.setdefault(bag_key(fp), {})
            if any(entry.get(k) != v for k, v in fields.items()):
                entry.update(fields)
                self._dirty = True

    def save(self) -> bool:
        """Write the cache if anything was added (merged with what another process wrote
        since it was read); True if written. A folder that cannot be written is skipped
        (a cache is never worth failing a command for)."""
        with self._lock:
            if not self._dirty:
                return False
            files: dict[str, dict[str, Any]] = {}
            bags: dict[str, dict[str, Any]] = {}
            self._read_into(files, bags)
            files.update(self._files)
            for key, entry in self._bags.items():
                bags[key] = {**bags.get(key, {}), **entry}
            text = json.dumps({"version": CACHE_VERSION, "files": files, "bags": bags},
                              ensure_ascii=False, allow_nan=False)
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(self.path, text)
            except (OSError, OutputError):
                return False
            self._dirty = False
            return True

"""Where label files live, and reading and writing them without ever losing one.

Saving is atomic (:mod:`contact_viewer.fsio`). ``save_labels`` writes the new document to a
temporary file in the target's folder, flushes and fsyncs it, hard-links (or, where links are
not supported, copies) the current file to ``BAG.contact.json.bak``, renames the temporary
file onto the target with ``os.replace`` and fsyncs the folder. Each step either leaves the
target as it was or swaps it in one rename, so a crash, a SIGKILL or a power cut at any point
leaves ``BAG.contact.json`` holding either the complete old document or the complete new one
(at worst a stray ``.BAG.contact.json.*.tmp`` remains beside it). The ``.bak`` always holds a
previous version that parsed and belonged to the same bag.

A file that cannot be read, or that belongs to another bag, is never overwritten: the user
has to move it away first, so a damaged file that might still be repaired by hand is kept.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from contact_viewer.bag.discover import bag_stem
from contact_viewer.errors import LabelFileError, OutputError
from contact_viewer.fsio import atomic_write_file, atomic_write_text
from contact_viewer.labels.schema import LabelFile

#: Suffix of a label file, after the bag's name.
LABEL_SUFFIX = ".contact.json"

#: Suffix added to the previous version kept by ``save_labels``.
BACKUP_SUFFIX = ".bak"


def label_name(bag: Path) -> str:
    """The label file's name for ``bag``.

    A ROS 1 bag or single storage file drops its suffix (``run3.bag`` ->
    ``run3.contact.json``); a ROS 2 bag folder keeps its whole name (``rosbag2_2024_05_01-
    10.00.00`` -> ``rosbag2_2024_05_01-10.00.00.contact.json``) because folder names often
    hold dots that are not suffixes.
    """
    return bag_stem(Path(bag)) + LABEL_SUFFIX


def label_path(bag: Path, labels_dir: Path | None = None) -> Path:
    """The label file of ``bag``: beside it (beside the folder for a ROS 2 bag) or in
    ``labels_dir`` when one is given.

    Two bags with the same name in different folders share a name under ``labels_dir``;
    the fingerprint stored in the file tells them apart, and ``load_labels`` refuses the
    other bag's file instead of showing wrong intervals.
    """
    bag = Path(bag)
    folder = Path(labels_dir) if labels_dir is not None else bag.parent
    return folder / label_name(bag)


def default_labels_dir() -> Path:
    """``$XDG_DATA_HOME/contact-viewer/labels`` (default ``~/.local/share/...``)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "contact-viewer" / "labels"


def default_label_path(bag: Path, labels_dir: Path | None = None) -> Path:
    """Where to keep ``bag``'s labels when the user named no place.

    Rule: beside the bag when the bag's folder is writable (a label file beside its bag
    travels with it when the folder is copied); otherwise in ``labels_dir``, by default
    ``default_labels_dir()``. Saving atomically needs the folder itself to be writable, not
    just the file, so that is what is checked.
    """
    bag = Path(bag)
    beside = label_path(bag)
    if os.access(beside.parent, os.W_OK | os.X_OK):
        return beside
    return label_path(bag, labels_dir if labels_dir is not None else default_labels_dir())


def backup_path(path: Path) -> Path:
    """The previous version kept beside ``path`` (``BAG.contact.json.bak``)."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def same_bag(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether two fingerprint dicts (``Fingerprint.to_dict()``) name the same bag."""
    return a.get("size") == b.get("size") and a.get("blake2b_sampled") == b.get(
        "blake2b_sampled")


def _describe(fp: Mapping[str, Any]) -> str:
    return f"size {fp.get('size')}, hash {fp.get('blake2b_sampled')}"


def load_labels(path: Path, *, expected_fingerprint: Mapping[str, Any] | None) -> LabelFile | None:
    """Read and validate a label file.

    Args:
        path: the label file.
        expected_fingerprint: the open bag's ``Fingerprint.to_dict()``; None skips the check
            (for tools that inspect a label file on its own).

    Returns:
        The document, or None when there is no file at ``path``.

    Raises:
        LabelFileError: the file cannot be read or parsed, is from a newer schema, or
            belongs to another bag.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as err:
        raise LabelFileError(f"cannot be read: {err.strerror or err}", path=path) from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise LabelFileError(f"is not UTF-8 text (byte {err.start})", path=path) from err
    doc = LabelFile.from_json(text, path)
    if expected_fingerprint is not None and not same_bag(doc.fingerprint, expected_fingerprint):
        raise LabelFileError(
            f"belongs to another bag ({_describe(doc.fingerprint)}; its name then was "
            f"{doc.bag_name!r}), not this one ({_describe(expected_fingerprint)}): move it "
            f"away, or keep labels elsewhere with a labels folder", path=path
        )
    return doc


def save_labels(path: Path, doc: LabelFile) -> None:
    """Write ``doc`` to ``path`` atomically, keeping the previous version as ``.bak``.

    Interrupting this at any point leaves ``path`` holding either the old or the new
    document, complete (see the module docstring for the steps).

    Raises:
        LabelFileError: ``path`` exists but cannot be read, does not parse, or belongs to
            another bag (it is left untouched); or the file cannot be written.
    """
    path = Path(path)
    if path.exists():
        try:
            load_labels(path, expected_fingerprint=doc.fingerprint)
        except LabelFileError as err:
            raise LabelFileError(
                f"refusing to overwrite it: {err.message}. Nothing was written; move the file "
                f"away (or repair it) and save again", path=path
            ) from err
        has_previous = True
    else:
        has_previous = False
    # Streamed: a long history is never held in memory twice.
    try:
        atomic_write_text(path, doc.iter_json(),
                          before_replace=(lambda: _keep_backup(path)) if has_previous else None)
    except OutputError as err:  # the label file's own, or its backup's (named then)
        where = "" if err.path == path else f"its backup {err.path} "
        raise LabelFileError(f"{where}{err.message}", path=path) from err


def _keep_backup(path: Path) -> None:
    """Make ``BAG.contact.json.bak`` a copy of the current ``path``, atomically."""

    def link_or_copy(tmp: Path) -> None:
        tmp.unlink()
        try:
            # A hard link costs nothing and cannot be half-written.
            os.link(path, tmp)
        except OSError:
            # Some filesystems (FAT, some network shares) have no hard links: copy instead.
            shutil.copy2(path, tmp)

    atomic_write_file(backup_path(path), link_or_copy, set_mode=False)

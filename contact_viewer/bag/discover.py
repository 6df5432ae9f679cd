"""What a bag is, and finding the bags in folders: the one definition every command uses.

A bag is one of

* a ROS 1 bag: a file named ``*.bag``;
* a ROS 2 bag folder: a folder holding a ``metadata.yaml`` (its storage files belong to it);
* a bare ROS 2 storage file: ``*.mcap`` or ``*.db3``.

Suffixes match whatever their case (``RUN.BAG``, ``take.MCAP``), as recorders on other file
systems and renamed copies write them. ``view``, ``info``, ``segment``, ``dataset``,
``train`` and ``evaluate`` all find bags with :func:`find_bags` (by these names). One named
bag file is read as what its content says, whatever its name (``bag.sniff``, through
``check_path`` in :mod:`contact_viewer.bag.open`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from contact_viewer.errors import BagError, ContactViewerError

#: Suffix of a ROS 1 bag file (lower case; matched whatever the file's case).
ROS1_SUFFIX = ".bag"
#: Suffixes of bare ROS 2 storage files.
ROS2_STORAGE_SUFFIXES: tuple[str, ...] = (".mcap", ".db3")
#: Every bag file suffix.
BAG_SUFFIXES: tuple[str, ...] = (ROS1_SUFFIX, *ROS2_STORAGE_SUFFIXES)
#: The file that makes a folder a ROS 2 bag.
ROS2_METADATA = "metadata.yaml"


def bag_suffix(path: Path | str) -> str | None:
    """The bag suffix of a file name in lower case (``RUN.BAG`` -> ``.bag``), or None.

    Only the name is looked at; a folder named ``x.bag`` still answers ``.bag``.
    """
    suffix = Path(path).suffix.lower()
    return suffix if suffix in BAG_SUFFIXES else None


def is_ros2_folder(path: Path) -> bool:
    """Whether ``path`` is a ROS 2 bag folder: a folder holding a ``metadata.yaml``."""
    return path.is_dir() and (path / ROS2_METADATA).is_file()


def is_ros1_bag(path: Path) -> bool:
    """Whether ``path`` names a ROS 1 bag: not a folder, suffix ``.bag`` in any case."""
    return bag_suffix(path) == ROS1_SUFFIX and not path.is_dir()


def is_storage_file(path: Path) -> bool:
    """Whether ``path`` names a bare ROS 2 storage file (``.mcap`` / ``.db3``, any case)."""
    return bag_suffix(path) in ROS2_STORAGE_SUFFIXES and not path.is_dir()


def bag_stem(path: Path) -> str:
    """A bag's name without its bag suffix (``RUN.BAG`` -> ``RUN``); a folder's name as it is.

    Only one bag suffix is dropped, so names with other dots (``run.2024-05-01.bag``) keep them.
    """
    if not path.is_dir() and bag_suffix(path) is not None:
        return path.name[: -len(path.suffix)]
    return path.name


def find_bags(paths: Iterable[Path]) -> tuple[list[Path], list[ContactViewerError]]:
    """The bags named by ``paths``: bags themselves, or folders searched recursively.

    A folder that is not a ROS 2 bag folder is searched for ROS 1 bags, ROS 2 bag folders
    (not searched further: their storage files belong to them) and bare ``.mcap`` / ``.db3``
    files, suffixes in any case. Hidden files and folders (``.name``) are skipped. A named
    path that is a file or a ROS 2 folder is taken as it is (reading it reports what is
    wrong with it), so is a path that does not exist.

    Returns:
        The bags, each once (by resolved path), in the order named, each folder's finds
        sorted by path; and a BagError for every named folder that holds no bag (the other
        paths still count).
    """
    found: list[Path] = []
    problems: list[ContactViewerError] = []
    for path in paths:
        path = Path(path)
        if not path.is_dir() or is_ros2_folder(path):
            found.append(path)
            continue
        inside = _search(path)
        if not inside:
            problems.append(BagError("no bags found in this folder (looked for .bag, .mcap, "
                                     ".db3 and ROS 2 bag folders with a metadata.yaml)",
                                     path=path))
        found += inside
    seen: set[Path] = set()
    unique: list[Path] = []
    for bag in found:
        key = bag.resolve() if bag.exists() else bag
        if key not in seen:
            seen.add(key)
            unique.append(bag)
    return unique, problems


def _search(folder: Path) -> list[Path]:
    bags: list[Path] = []
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        keep = []
        for name in sorted(dirs):
            if name.startswith("."):
                continue
            if is_ros2_folder(here / name):
                bags.append(here / name)
            else:
                keep.append(name)
        dirs[:] = keep
        bags += [here / name for name in sorted(files)
                 if not name.startswith(".") and bag_suffix(name) is not None]
    return sorted(bags, key=str)

"""The four contact classes and how a bag's class is read from its file name."""

from __future__ import annotations

import re
from pathlib import Path

#: Class order used everywhere (the authors' order: leaf 0, twig 1, trunk 2, ambient 3).
CLASSES: tuple[str, ...] = ("leaf", "twig", "trunk", "ambient")

#: The class of non-contact intervals.
AMBIENT = "ambient"

#: Display colours (RGB) per class, shared by the viewer and exported pictures.
CLASS_COLORS: dict[str, tuple[int, int, int]] = {
    "leaf": (76, 175, 80),
    "twig": (255, 152, 0),
    "trunk": (121, 85, 72),
    "ambient": (120, 144, 156),
}

_CLASS_RE = re.compile("|".join(CLASSES), re.IGNORECASE)


def class_from_filename(path: str | Path) -> str | None:
    """Return the first of leaf, twig, trunk, ambient found in the file name, or None.

    Only the last path component is searched (a folder called ``leaf_runs`` does not label
    every bag in it). ``letwig1.4.bag`` -> ``twig``; ``umass_tree1_robot_leaf2.bag`` -> ``leaf``.
    """
    match = _CLASS_RE.search(Path(path).name)
    return match.group(0).lower() if match else None

"""The four contact classes and how a bag's class is read from its file name."""

from __future__ import annotations

import re
from pathlib import Path

#: Class order used everywhere (the authors' order: leaf 0, twig 1, trunk 2, ambient 3).
CLASSES: tuple[str, ...] = ("leaf", "twig", "trunk", "ambient")

#: The class of non-contact intervals.
AMBIENT = "ambient"

#: Display colours (RGB) per class, shared by the viewer and exported pictures. Readable on
#: a dark and a light background: relative luminance 0.2-0.45 (the viewer's tests keep every
#: logged colour in 0.08-0.8), and apart in hue and luminance.
CLASS_COLORS: dict[str, tuple[int, int, int]] = {
    "leaf": (67, 160, 71),
    "twig": (245, 166, 35),
    "trunk": (176, 110, 60),
    "ambient": (120, 144, 156),
}

#: The state of a manual interval of class ``c`` on a lane: ``c + MANUAL_SUFFIX``.
MANUAL_SUFFIX = " (manual)"
#: What a lane's bar reads for a manual interval: ``leaf·m`` (short, so it fits a bar; the
#: state itself stays ``leaf (manual)``).
MANUAL_LABEL_SUFFIX = "·m"
UNKNOWN_COLOR = (158, 158, 158)


def lane_states() -> tuple[list[str], list[str], list[tuple[int, int, int]]]:
    """(values, labels, colours) of an interval lane's states: each class, automatic and
    manual (``leaf (manual)``, the class colour too), and ``unknown``. The labels are what a
    lane's bars read, short so they fit: the class (``ambient`` is no contact), ``leaf·m``
    for a manual interval."""
    values: list[str] = []
    labels: list[str] = []
    colors: list[tuple[int, int, int]] = []
    for state in [*CLASSES, "unknown"]:
        color = CLASS_COLORS.get(state, UNKNOWN_COLOR)
        values += [state, state + MANUAL_SUFFIX]
        labels += [state, state + MANUAL_LABEL_SUFFIX]
        colors += [color, color]
    return values, labels, colors


_CLASS_RE = re.compile("|".join(CLASSES), re.IGNORECASE)


def class_from_filename(path: str | Path) -> str | None:
    """Return the first of leaf, twig, trunk, ambient found in the file name, or None.

    Only the last path component is searched (a folder called ``leaf_runs`` does not label
    every bag in it). ``letwig1.4.bag`` -> ``twig``; ``umass_tree1_robot_leaf2.bag`` -> ``leaf``.
    """
    match = _CLASS_RE.search(Path(path).name)
    return match.group(0).lower() if match else None

"""The confusion matrix as a picture (numpy and PIL, no matplotlib) and its error cells.

An *error cell* is an off-diagonal cell (truth != prediction) holding at least one window.
The picture shades each cell by its row-normalised rate (recall on the diagonal) and marks
every error cell so that a single misclassified window is still seen at a glance: a red
fill of at least :data:`MIN_ERROR_SHADE` and a bright outline. Class names are written in a
light grey beside a swatch of their colour (``segments.classes.CLASS_COLORS``), so a dark
class colour (trunk's brown) stays readable on the picture's dark ground.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.segments.classes import CLASS_COLORS

#: Picture ground, empty-cell fill, text and error-outline colours (RGB).
BACKGROUND = (24, 24, 28)
EMPTY_CELL = (36, 36, 42)
TEXT = (235, 235, 235)
DIM_TEXT = (180, 180, 180)
CORRECT_FILL = (60, 160, 90)
ERROR_FILL = (220, 70, 60)
ERROR_OUTLINE = (255, 214, 0)
#: The least share of ERROR_FILL an error cell gets, however few its windows.
MIN_ERROR_SHADE = 0.45
#: Width of an error cell's outline, pixels.
OUTLINE_PX = 4


#: Left margin of the matrix (the truth names), pixels.
LEFT_PX = 124


def cell_box(i: int, j: int, *, title: bool, cell: int = 72) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1; inclusive) of cell (truth ``i``, prediction ``j``) in a
    :func:`confusion_picture` (with or without a title, ``cell`` pixels a cell)."""
    x0, y0 = LEFT_PX + j * cell, (60 if title else 40) + i * cell
    return x0, y0, x0 + cell - 2, y0 + cell - 2


def error_cells(confusion: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Per cell: off the diagonal and holding at least one window."""
    cm = np.asarray(confusion, dtype=np.int64)
    return (cm > 0) & ~np.eye(cm.shape[0], dtype=bool)


def error_list(confusion: npt.ArrayLike, classes: Sequence[str]) -> list[dict[str, Any]]:
    """The error cells, most windows first (ties: truth, then prediction, in class order):
    ``{"truth", "prediction", "windows", "share"}``, ``share`` the fraction of that truth's
    windows."""
    cm = np.asarray(confusion, dtype=np.int64)
    rows = cm.sum(axis=1)
    out = [{"truth": classes[i], "prediction": classes[j], "windows": int(cm[i, j]),
            "share": float(cm[i, j] / rows[i])}
           for i, j in zip(*np.nonzero(error_cells(cm)), strict=True)]
    return sorted(out, key=lambda e: -e["windows"])  # stable: class order within a count


def confusion_picture(confusion: npt.ArrayLike, classes: Sequence[str], *, title: str = "",
                      cell: int = 72) -> npt.NDArray[np.uint8]:
    """The confusion matrix as an RGB picture (H, W, 3) uint8: counts in cells shaded by the
    row-normalised rate, error cells marked (see the module docstring), class names with
    their colour's swatch on both axes (rows truth, columns prediction)."""
    from PIL import Image, ImageDraw, ImageFont

    cm = np.asarray(confusion, dtype=np.int64)
    k = len(classes)
    font = ImageFont.load_default(size=14)
    small = ImageFont.load_default(size=12)
    left, top = cell_box(0, 0, title=bool(title), cell=cell)[:2]
    width, height = left + k * cell + 20, top + k * cell + 50
    img = Image.new("RGB", (width, height), BACKGROUND)
    draw = ImageDraw.Draw(img)
    if title:
        draw.text((10, 8), title, fill=TEXT, font=font)
    rows = cm.sum(axis=1, keepdims=True)
    rate = np.divide(cm, rows, out=np.zeros(cm.shape, dtype=np.float64), where=rows > 0)
    errors = error_cells(cm)
    for i in range(k):
        for j in range(k):
            box_xy = cell_box(i, j, title=bool(title), cell=cell)
            x0, y0 = box_xy[:2]
            share = max(rate[i, j], MIN_ERROR_SHADE) if errors[i, j] else rate[i, j]
            base = np.array(CORRECT_FILL if i == j else ERROR_FILL, dtype=np.float64)
            colour = tuple(int(v) for v in np.array(EMPTY_CELL) * (1 - share) + base * share)
            draw.rectangle(box_xy, fill=colour,
                           outline=ERROR_OUTLINE if errors[i, j] else None,
                           width=OUTLINE_PX if errors[i, j] else 0)
            text = str(int(cm[i, j]))
            box = draw.textbbox((0, 0), text, font=font)
            draw.text((x0 + (cell - box[2]) / 2, y0 + (cell - box[3]) / 2), text,
                      fill=(255, 255, 255) if cm[i, j] else DIM_TEXT, font=font)
    for i, c in enumerate(classes):
        swatch = CLASS_COLORS.get(c, DIM_TEXT)
        y = top + i * cell + cell / 2 - 7
        draw.rectangle([8, y + 1, 20, y + 13], fill=swatch, outline=TEXT)
        draw.text((26, y), c, fill=TEXT, font=small)
        box = draw.textbbox((0, 0), c, font=small)
        x = left + i * cell + (cell - box[2] - 16) / 2
        y = top + k * cell + 6
        draw.rectangle([x, y + 1, x + 12, y + 13], fill=swatch, outline=TEXT)
        draw.text((x + 16, y), c, fill=TEXT, font=small)
    draw.text((left, top - 18), "prediction ->", fill=DIM_TEXT, font=small)
    draw.text((8, top - 18), "truth", fill=DIM_TEXT, font=small)
    if errors.any():
        draw.rectangle([left, top + k * cell + 30, left + 12, top + k * cell + 42],
                       outline=ERROR_OUTLINE, width=2)
        draw.text((left + 18, top + k * cell + 29), "error (truth != prediction)",
                  fill=DIM_TEXT, font=small)
    return np.asarray(img, dtype=np.uint8)

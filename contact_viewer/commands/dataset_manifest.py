"""The manifest of a dataset (``dataset.csv``): its rows, their columns, the split of whole
groups into train and validation, and removing what an earlier manifest lists.

``commands.dataset`` cuts the windows and writes the files a row names; the layout, the
naming and the split rule are described there.
"""

from __future__ import annotations

import contextlib
import csv
import io
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from contact_viewer.errors import ParameterError
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.session.split import split_groups, stratum_of

#: File name of the manifest inside the output folder.
MANIFEST = "dataset.csv"

#: Manifest columns, in order (``split`` is appended when a split is made).
COLUMNS: tuple[str, ...] = ("audio_file", "image_file", "category", "bag", "embodiment",
                            "t_start_s", "t_end_s", "segment", "source")


@dataclass(frozen=True)
class DatasetRow:
    """One window: a manifest row.

    Attributes:
        audio_file: WAV path relative to the output folder (``audio/...wav``).
        image_file: JPEG path relative to the output folder, or ``""`` without a frame.
        category: the window's class (the interval's label).
        bag: the bag's file or folder name.
        embodiment: ``probe`` or ``robot``.
        t_start_s, t_end_s: the window, seconds from the bag's first message.
        segment: index of the interval it lies in (in the bag's label file or analysis).
        source: that interval's ``auto`` or ``manual``.
        group: the split group (bag name or specimen); not a column.
        split: ``train`` or ``val`` once split, else None.
        frame_ns: bag time of the chosen frame (ns), or None; not a column.
    """

    audio_file: str
    image_file: str
    category: str
    bag: str
    embodiment: str
    t_start_s: float
    t_end_s: float
    segment: int
    source: str
    group: str = ""
    split: str | None = None
    frame_ns: int | None = None

    def cells(self, with_split: bool) -> list[str]:
        """The manifest cells, times with 6 decimals."""
        out = [self.audio_file, self.image_file, self.category, self.bag, self.embodiment,
               f"{self.t_start_s:.6f}", f"{self.t_end_s:.6f}", str(self.segment), self.source]
        return [*out, self.split or ""] if with_split else out


def assign_splits(rows: Sequence[DatasetRow], fraction: float, seed: int = 0
                  ) -> list[DatasetRow]:
    """Rows with ``split`` set to ``train`` or ``val``, whole groups to one side.

    The rule is :func:`~contact_viewer.session.split.split_groups` (``train`` uses it too),
    each group stratified by the contact class of its windows. Deterministic for the same
    rows and seed.
    """
    if not 0 < fraction < 1:
        raise ParameterError(f"split={fraction!r} must be a fraction in (0, 1)")
    counts: dict[str, int] = {}
    classes: dict[str, dict[str, int]] = {}
    for row in rows:
        counts[row.group] = counts.get(row.group, 0) + 1
        per_class = classes.setdefault(row.group, {})
        per_class[row.category] = per_class.get(row.category, 0) + 1
    strata = {g: stratum_of(c, AMBIENT) for g, c in classes.items()}
    val = split_groups(counts, fraction, seed, strata=strata)
    return [replace(r, split="val" if r.group in val else "train") for r in rows]


def manifest_text(rows: Iterable[DatasetRow], *, with_split: bool) -> str:
    """``dataset.csv`` as text (``\\n`` line ends)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([*COLUMNS, "split"] if with_split else COLUMNS)
    for row in rows:
        writer.writerow(row.cells(with_split))
    return out.getvalue()


def remove_previous(out_dir: Path) -> None:
    """Delete the files an earlier manifest in ``out_dir`` lists, then the manifest."""
    manifest = out_dir / MANIFEST
    with manifest.open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            for key in ("audio_file", "image_file"):
                rel = row.get(key) or ""
                target = (out_dir / rel).resolve()
                if rel and target.is_relative_to(out_dir.resolve()):
                    with contextlib.suppress(FileNotFoundError):
                        target.unlink()
    manifest.unlink()

"""A bag's label file: finding it, reading it safely, and making one from an analysis.

Every command goes through here, so "the label file wins when it exists" holds everywhere.
"""

from __future__ import annotations

import getpass
from pathlib import Path

from contact_viewer import __version__
from contact_viewer.analysis import Analysis, AnalysisSettings
from contact_viewer.bag.fingerprint import Fingerprint
from contact_viewer.labels.schema import LabelFile, utc_now
from contact_viewer.labels.store import default_label_path, default_labels_dir, label_path, load_labels
from contact_viewer.segments.params import ALGORITHM_VERSION


def find_label_file(bag: Path, labels_dir: Path | None = None) -> Path:
    """The label file of ``bag``: an existing one first, else where a new one goes.

    Looked for, in order: under ``labels_dir`` (when given), beside the bag, and in the
    default labels folder (used when the bag's folder is read-only).
    """
    candidates = ([label_path(bag, labels_dir)] if labels_dir is not None else []) + [
        label_path(bag), label_path(bag, default_labels_dir())]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    return label_path(bag, labels_dir) if labels_dir is not None else default_label_path(bag)


def read_bag_labels(bag: Path, fingerprint: Fingerprint, labels_dir: Path | None = None
                    ) -> tuple[Path, LabelFile | None]:
    """(path, document or None). Raises LabelFileError for a corrupt or foreign file."""
    path = find_label_file(bag, labels_dir)
    return path, load_labels(path, expected_fingerprint=fingerprint.to_dict())


def current_user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):  # no passwd entry (containers)
        return "unknown"


def labels_from_analysis(bag: Path, fingerprint: Fingerprint, analysis: Analysis,
                         settings: AnalysisSettings) -> LabelFile:
    """A fresh label file holding the automatic intervals of ``analysis``."""
    now = utc_now()
    return LabelFile(
        bag_name=Path(bag).name,
        fingerprint=fingerprint.to_dict(),
        label=analysis.label,
        preset=settings.preset,
        params=settings.params.to_dict(),
        algorithm_version=ALGORITHM_VERSION,
        segments=analysis.segments,
        created_by=f"{current_user()} (contact-viewer {__version__})",
        created_at=now,
        updated_at=now,
    )

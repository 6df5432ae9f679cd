"""Label files: the schema, safe storage, hand edits with undo, and other tools' formats.

``schema`` defines the versioned JSON document (``LabelFile``), ``reading`` the ``Reading``
of the audio it was made from, ``values`` what makes each value in it valid (times, class
names, UTC times, interval lists); ``store`` finds, loads and atomically saves it;
``session.label_file`` checks it against the current reading (``check_labels``); ``edits``
holds the pure interval edits and the undoable ``EditSession``; ``formats`` exports to and
imports from CSV, TSV, JSON, Audacity label tracks and Praat TextGrids.
"""

from contact_viewer.labels.edits import (
    OPS,
    EditSession,
    add_interval,
    delete_at,
    flip_contact_at,
    merge_with_next,
    relabel_at,
    replace_auto_segments,
    set_end_at,
    set_start_at,
    split_at,
)
from contact_viewer.labels.formats import FORMATS, export_labels, format_from_path, import_labels
from contact_viewer.labels.reading import Reading
from contact_viewer.labels.schema import SCHEMA_VERSION, Edit, LabelFile
from contact_viewer.labels.store import (
    default_label_path,
    default_labels_dir,
    label_path,
    load_labels,
    save_labels,
)

__all__ = [
    "FORMATS",
    "OPS",
    "SCHEMA_VERSION",
    "Edit",
    "EditSession",
    "LabelFile",
    "Reading",
    "add_interval",
    "default_label_path",
    "default_labels_dir",
    "delete_at",
    "export_labels",
    "flip_contact_at",
    "format_from_path",
    "import_labels",
    "label_path",
    "load_labels",
    "merge_with_next",
    "relabel_at",
    "replace_auto_segments",
    "save_labels",
    "set_end_at",
    "set_start_at",
    "split_at",
]

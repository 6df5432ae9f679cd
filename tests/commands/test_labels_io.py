"""``commands.labels_io``: export a bag's intervals, import them into another bag's label
file, as a script calls them."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from command_bags import CONTACTS, assert_planted
from lock_holder import lock_held_elsewhere

from contact_viewer.commands.labels_io import (
    EXPORT_SUFFIXES,
    ExportSettings,
    ImportSettings,
    export_label_files,
    import_label_file,
)
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import ConfigError, LabelFileError
from contact_viewer.labels.store import load_labels
from contact_viewer.synthetic import BagTruth

pytestmark = pytest.mark.usefixtures("isolated")


def test_export_without_a_label_file_gives_the_automatic_contacts(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    run = export_label_files([probe_bag.path], ExportSettings(
        format="csv", session=BagSettings(labels_dir=tmp_path / "labels")))
    [item] = run.exported
    assert item.target is None and "automatic intervals" in item.origin
    lines = item.text.strip().splitlines()
    assert lines[0] == "onset,duration,label,contact,source"
    contacts = [(float(a), float(a) + float(d)) for a, d, _label, contact, _src in
                (line.split(",") for line in lines[1:]) if contact == "1"]
    assert_planted(contacts)


def test_an_exported_textgrid_imports_into_another_bag_as_manual_intervals(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    out = tmp_path / "exports"
    session = BagSettings(labels_dir=tmp_path / "labels")
    run = export_label_files([probe_bag.path], ExportSettings(format="textgrid", out=out,
                                                              out_is_dir=True, session=session))
    target = out / ("probe_leaf1" + EXPORT_SUFFIXES["textgrid"])
    assert [e.target for e in run.exported] == [target] and target.is_file()

    other = tmp_path / "copy_leaf1.bag"
    shutil.copy(probe_bag.path, other)
    result = import_label_file(target, other, ImportSettings(labels_dir=tmp_path / "labels",
                                                             user="tester"))
    assert result.replaced is None and result.format == "textgrid"
    stored = load_labels(result.label_file, expected_fingerprint=None)
    assert stored is not None and stored.history[-1].user == "tester"
    assert all(s.source == "manual" for s in stored.segments)
    assert_planted([(s.start_s, s.end_s) for s in stored.segments if s.contact], CONTACTS)


def test_a_missing_file_is_a_label_file_error_and_a_format_is_needed(
        probe_bag: BagTruth, tmp_path: Path) -> None:
    with pytest.raises(LabelFileError, match="no such file"):
        import_label_file(tmp_path / "none.csv", probe_bag.path,
                          ImportSettings(labels_dir=tmp_path / "labels"))
    with pytest.raises(ConfigError, match="--format"):
        export_label_files([probe_bag.path], ExportSettings(out=tmp_path / "dir",
                                                            out_is_dir=True))


def test_labels_import_leaves_a_label_file_an_editor_holds(probe_bag: BagTruth,
                                                           tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    settings = SegmentSettings(session=BagSettings(labels_dir=labels))
    [made] = segment_bags([probe_bag.path], settings).results
    assert made.label_file is not None
    csv = tmp_path / "edited.csv"
    csv.write_text("start_s,end_s,label,contact\n1.0,2.0,twig,1\n", encoding="utf-8")
    before = made.label_file.read_bytes()
    with lock_held_elsewhere(made.label_file) as pid, pytest.raises(
            LabelFileError, match=f"process {pid}"):
        import_label_file(csv, probe_bag.path, ImportSettings(labels_dir=labels))
    assert made.label_file.read_bytes() == before
    stored = load_labels(made.label_file, expected_fingerprint=None)
    assert stored is not None
    assert_planted([(s.start_s, s.end_s) for s in stored.segments if s.contact])

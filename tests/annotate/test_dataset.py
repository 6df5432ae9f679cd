"""The dataset page's table (annotate.dataset) on real bags and label files: each label-file
state, the segment's warnings and disagreement from the summary cache, the review record
saved in the label file, the "review first" order, and no bag decoded to list it."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from dataset_bags import write_dataset
from lock_holder import lock_held_elsewhere

from contact_viewer.annotate.dataset import (
    REVIEW_RULE,
    BagRow,
    DatasetTable,
    mark_reviewed,
    review_order,
)
from contact_viewer.commands.segment import SegmentSettings, segment_bags
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import LabelFileError
from contact_viewer.labels.store import load_labels
from contact_viewer.session.summary_cache import SummaryCache, cache_path


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("dataset")


@pytest.fixture
def bags(folder: Path) -> list[Path]:
    return write_dataset(folder / "bags", 6)


def _table(bags: list[Path], labels: Path) -> DatasetTable:
    return DatasetTable(bags, labels, SummaryCache(cache_path(labels)))


def test_rows_come_from_label_files_and_the_segment_summary(bags: list[Path],
                                                            tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    segment_bags(bags[:4], SegmentSettings(session=BagSettings(labels_dir=labels)))
    rows = _table(bags, labels).rows
    assert [r.state for r in rows] == ["automatic"] * 4 + ["none"] * 2
    first = rows[0]
    assert (first.label, first.embodiment, first.contacts) == ("leaf", "probe", 1)
    assert rows[1].embodiment == "robot" and rows[2].contacts == 2
    assert first.duration_s == pytest.approx(4.0, abs=0.05)
    assert first.disagreement_s is not None and first.warnings == ()
    # No label file: no contacts, its duration from the bag's index (cached).
    assert rows[4].contacts is None and rows[4].duration_s == pytest.approx(5.0, abs=0.05)
    cached = json.loads(cache_path(labels).read_text(encoding="utf-8"))
    assert len(cached["files"]) == 6 and len(cached["bags"]) == 6


def test_edited_held_unreadable_and_reading_changed(bags: list[Path], tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    segment_bags(bags[:4], SegmentSettings(session=BagSettings(labels_dir=labels)))
    table = _table(bags, labels)
    # A person's interval: edited.
    doc = load_labels(table.rows[0].label_path, expected_fingerprint=None)
    assert doc is not None
    text = json.loads(doc.to_json())
    text["segments"][0]["source"] = "manual"
    table.rows[0].label_path.write_text(json.dumps(text), encoding="utf-8")
    # Made from another reading than segment saw: reading changed, and what changed.
    path = table.rows[1].label_path
    text = json.loads(path.read_text(encoding="utf-8"))
    text["reading"]["sample_rate_hz"] = 11025
    path.write_text(json.dumps(text), encoding="utf-8")
    # Not JSON: unreadable, named.
    table.rows[2].label_path.write_text("{", encoding="utf-8")
    with lock_held_elsewhere(table.rows[3].label_path, "tune of it"):
        rows = _table(bags, labels).rows
    assert rows[0].state == "edited" and rows[0].manual == 1
    assert rows[1].state == "reading changed" and "11025" in rows[1].detail
    assert rows[2].state == "unreadable" and "not valid JSON" in rows[2].detail
    assert rows[3].state == "held" and "tune of it" in rows[3].detail
    # Released: it is automatic again.
    assert _table(bags, labels).rows[3].state == "automatic"


def test_review_is_saved_in_the_label_file(bags: list[Path], tmp_path: Path) -> None:
    labels = tmp_path / "labels"
    segment_bags(bags[:1], SegmentSettings(session=BagSettings(labels_dir=labels)))
    table = _table(bags, labels)
    mark_reviewed(table.rows[0], "ana")
    row = table.refresh(0)
    assert row.review is not None and row.review.user == "ana"
    written = json.loads(row.label_path.read_text(encoding="utf-8"))
    assert written["review"]["user"] == "ana" and written["review"]["time"].endswith("Z")
    assert written["segments"] == json.loads(
        row.label_path.with_name(row.label_path.name + ".bak").read_text())["segments"]
    mark_reviewed(row, "ana", reviewed=False)
    assert table.refresh(0).review is None
    # No label file yet: refused, naming what to do; nothing written.
    with pytest.raises(LabelFileError, match="no label file yet"):
        mark_reviewed(table.rows[5], "ana")
    assert not table.rows[5].label_path.exists()
    with lock_held_elsewhere(row.label_path), pytest.raises(LabelFileError, match="being edited"):
        mark_reviewed(row, "bob")


def test_review_first_order_follows_its_rule(tmp_path: Path) -> None:
    def row(name: str, **changes: object) -> BagRow:
        base = BagRow(bag=tmp_path / name, label_path=tmp_path / f"{name}.json", label="leaf",
                      embodiment="probe", duration_s=5.0, size_bytes=1, state="automatic")
        return dataclasses.replace(base, **changes)  # type: ignore[arg-type]

    from contact_viewer.labels.schema import Review

    rows = [row("a_reviewed.bag", review=Review("ana", "2025-05-01T10:00:00.000Z")),
            row("b_plain.bag"), row("c_disagrees.bag", disagreement_s=0.8),
            row("d_warned.bag", warnings=("noise floor high",)), row("e_held.bag", state="held"),
            row("f_errors.bag", errors=4), row("g_changed.bag", state="reading changed"),
            row("h_more_disagreement.bag", disagreement_s=1.5)]
    names = [rows[i].name.split("_")[0] for i in review_order(rows)]
    assert names == ["e", "g", "d", "h", "c", "f", "b", "a"]
    assert "held" in REVIEW_RULE and "disagreement" in REVIEW_RULE


def test_a_cached_fingerprint_is_not_hashed_again(bags: list[Path], tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    labels = tmp_path / "labels"
    _table(bags, labels)
    import contact_viewer.session.summary_cache as summary_cache

    hashed: list[Path] = []
    real = summary_cache.fingerprint
    monkeypatch.setattr(summary_cache, "fingerprint", lambda p: hashed.append(p) or real(p))
    _table(bags, labels)
    assert hashed == []
    bags[0].touch()  # a new modification time: hashed again (the same bytes: the same row)
    rows = _table(bags, labels).rows
    assert hashed == [bags[0]] and rows[0].duration_s == pytest.approx(4.0, abs=0.05)

"""LabelFile: round trip, and every kind of invalid file refused with a clear message."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pytest

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.schema import SCHEMA_VERSION, Edit, LabelFile, Review
from contact_viewer.segments.segment import Segment

MakeDoc = Callable[..., LabelFile]


def test_round_trip_is_exact(make_doc: MakeDoc) -> None:
    doc = make_doc(history=(Edit("split", {"t": 1.5}, "ana", "2025-05-01T10:01:00.000Z"),))
    text = doc.to_json()
    assert LabelFile.from_json(text) == doc
    assert json.loads(text)["schema_version"] == SCHEMA_VERSION
    assert text.endswith("\n")


def test_times_are_rounded_to_the_microsecond(make_doc: MakeDoc) -> None:
    doc = make_doc(segments=(Segment(0.1234564, 1.0000004, True, "leaf"),))
    assert doc.segments[0].start_s == 0.123456
    assert LabelFile.from_json(doc.to_json()) == doc


def test_updated_at_defaults_to_created_at(make_doc: MakeDoc) -> None:
    doc = make_doc()
    assert doc.updated_at == doc.created_at


def test_utf8_labels_and_names_survive(make_doc: MakeDoc) -> None:
    doc = make_doc(bag_name="pommier_feuille_leaf.bag",
                   segments=(Segment(0, 1, True, "feuille-é"),))
    assert LabelFile.from_json(doc.to_json()) == doc


def _mutated(doc: LabelFile, **changes: Any) -> str:
    data = json.loads(doc.to_json())
    data.update(changes)
    return json.dumps(data)


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"schema_version": 0}, "schema_version"),
        ({"schema_version": "1"}, "schema_version"),
        ({"bag_name": ""}, "bag_name"),
        ({"label": 3}, "label"),
        ({"fingerprint": {"size": 1}}, "fingerprint"),
        ({"fingerprint": {"size": -1, "blake2b_sampled": "ab"}}, "fingerprint.size"),
        ({"fingerprint": {"size": 1, "blake2b_sampled": "XYZ"}}, "blake2b_sampled"),
        ({"params": {"alpha_offset": "high"}}, "params.alpha_offset"),
        ({"params": []}, "params"),
        ({"algorithm_version": 1.5}, "algorithm_version"),
        ({"created_at": "yesterday"}, "created_at"),
        ({"updated_at": "2025-05-01T10:00:00+02:00"}, "UTC"),
        ({"preset": ""}, "preset"),
        ({"segments": {}}, "segments"),
        ({"extra": 1}, "unknown field"),
        ({"history": [{"op": "split", "args": {}, "user": "", "time": "2025-05-01T10:00:00Z"}]},
         "user"),
        ({"history": [{"op": "split", "args": [], "user": "a", "time": "2025-05-01T10:00:00Z"}]},
         "args"),
        ({"review": {"user": "", "time": "2025-05-01T10:00:00Z"}}, "review: user"),
        ({"review": {"user": "ana", "time": "today"}}, "review: time"),
        ({"review": {"user": "ana"}}, "review must be null or an object"),
    ],
)
def test_invalid_fields_are_named(make_doc: MakeDoc, changes: dict[str, Any],
                                  needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle) as info:
        LabelFile.from_json(_mutated(make_doc(), **changes), "x.contact.json")
    assert "x.contact.json" in str(info.value)


def _with_segments(doc: LabelFile, segments: list[dict[str, Any]]) -> str:
    return _mutated(doc, segments=segments)


def _seg(start: Any, end: Any, **changes: Any) -> dict[str, Any]:
    item = {"start_s": start, "end_s": end, "contact": True, "label": "leaf", "source": "auto"}
    item.update(changes)
    return item


@pytest.mark.parametrize(
    ("segments", "needle"),
    [
        ([_seg(1.0, 1.0)], "greater than start_s"),
        ([_seg(2.0, 1.0)], "greater than start_s"),
        ([_seg(0.0, 2.0), _seg(1.0, 3.0)], "overlaps"),
        ([_seg(5.0, 6.0), _seg(1.0, 2.0)], "not sorted"),
        ([_seg(0.0, 1.0, source="robot")], "source"),
        ([_seg(0.0, 1.0, contact="yes")], "contact"),
        ([_seg(0.0, 1.0, label="le\taf")], "control characters"),
        ([_seg(0.0, 1.0, label="")], "label"),
        ([_seg("0", 1.0)], "start_s must be a number"),
        ([_seg(True, 1.0)], "start_s must be a number"),
        ([_seg(float("nan"), 1.0)], "finite"),
        ([{"start_s": 0, "end_s": 1}], "keys"),
    ],
)
def test_invalid_segments_are_refused(make_doc: MakeDoc, segments: list[dict[str, Any]],
                                      needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle):
        LabelFile.from_json(_with_segments(make_doc(), segments), "x.contact.json")


def test_touching_intervals_are_valid(make_doc: MakeDoc) -> None:
    text = _with_segments(make_doc(), [_seg(0.0, 1.0), _seg(1.0, 2.0, label="ambient",
                                                             contact=False)])
    assert len(LabelFile.from_json(text).segments) == 2


def test_not_json_reports_line(make_doc: MakeDoc) -> None:
    text = make_doc().to_json()[:-10]
    with pytest.raises(LabelFileError, match=r"not valid JSON \(line \d+"):
        LabelFile.from_json(text, "x.contact.json")


def test_not_an_object() -> None:
    with pytest.raises(LabelFileError, match="JSON object"):
        LabelFile.from_json("[1, 2]")


def test_newer_schema_names_both_versions(make_doc: MakeDoc) -> None:
    text = _mutated(make_doc(), schema_version=SCHEMA_VERSION + 1, new_field="x")
    with pytest.raises(LabelFileError) as info:
        LabelFile.from_json(text, "b.contact.json")
    message = str(info.value)
    assert f"schema version {SCHEMA_VERSION + 1}" in message
    assert f"reads version {SCHEMA_VERSION}" in message
    assert "upgrade" in message


def test_missing_field(make_doc: MakeDoc) -> None:
    data = json.loads(make_doc().to_json())
    del data["label"]
    with pytest.raises(LabelFileError, match=r"missing field.*label"):
        LabelFile.from_json(json.dumps(data))


def test_construction_validates(make_doc: MakeDoc) -> None:
    with pytest.raises(LabelFileError, match="overlaps"):
        make_doc(segments=(Segment(0, 2, True, "leaf"), Segment(1, 3, True, "leaf")))
    with pytest.raises(LabelFileError, match="args"):
        make_doc(history=(Edit("x", {"t": object()}, "ana", "2025-05-01T10:00:00Z"),))


def test_edit_args_are_copied() -> None:
    args = {"t": 1.0}
    edit = Edit("split", args, "ana", "2025-05-01T10:00:00Z")
    args["t"] = 2.0
    assert edit.args == {"t": 1.0}


def test_review_round_trips_and_older_files_load_unreviewed(make_doc: MakeDoc) -> None:
    doc = make_doc(review=Review("ana", "2025-05-01T10:05:00.000Z"))
    text = doc.to_json()
    assert json.loads(text)["review"] == {"user": "ana", "time": "2025-05-01T10:05:00.000Z"}
    assert LabelFile.from_json(text) == doc
    # A schema-3 file has no review field (and may not have one): it loads unreviewed.
    old = json.loads(make_doc().to_json())
    del old["review"]
    old["schema_version"] = 3
    loaded = LabelFile.from_json(json.dumps(old))
    assert loaded.review is None and loaded.schema_version == SCHEMA_VERSION
    old["review"] = None
    with pytest.raises(LabelFileError, match=r"unknown field.*review"):
        LabelFile.from_json(json.dumps(old))

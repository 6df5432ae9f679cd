"""The manifest of a dataset (``commands.dataset_manifest``): rows as cells, the split of
whole groups, and removing only what an earlier manifest lists inside its folder."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from contact_viewer.commands.dataset_manifest import (
    COLUMNS,
    MANIFEST,
    DatasetRow,
    assign_splits,
    manifest_text,
    remove_previous,
)
from contact_viewer.errors import ParameterError


def _row(i: int, group: str, category: str = "leaf") -> DatasetRow:
    return DatasetRow(f"audio/w{i}.wav", f"images/w{i}.jpg" if i % 2 else "", category,
                      f"{group}.bag", "probe", 0.4 * i, 0.4 * i + 0.8, i % 3, "auto",
                      group=group)


def test_assign_splits_is_deterministic_and_balanced() -> None:
    rows = [DatasetRow(f"a{i}", "", "leaf", f"bag{i % 10}", "probe", 0.0, 0.8, 0, "auto",
                       group=f"bag{i % 10}") for i in range(100)]
    a = assign_splits(rows, 0.2, seed=3)
    assert a == assign_splits(rows, 0.2, seed=3)
    assert sum(r.split == "val" for r in a) == 20
    assert a != assign_splits(rows, 0.2, seed=4)


def test_a_group_never_straddles_the_split() -> None:
    rows = [_row(i, f"bag{i % 7}", "ambient" if i % 4 == 0 else "leaf") for i in range(70)]
    sides: dict[str, set[str | None]] = {}
    for row in assign_splits(rows, 0.3, seed=1):
        sides.setdefault(row.group, set()).add(row.split)
    assert all(len(s) == 1 for s in sides.values())
    assert {next(iter(s)) for s in sides.values()} == {"train", "val"}


@pytest.mark.parametrize("fraction", [0.0, 1.0, -0.1, 1.5])
def test_a_split_fraction_outside_zero_one_is_refused(fraction: float) -> None:
    with pytest.raises(ParameterError, match="split="):
        assign_splits([_row(0, "a")], fraction)


def test_manifest_text_has_the_authors_columns_first_and_microsecond_times() -> None:
    rows = [_row(1, "probe_leaf1"), _row(2, "probe_leaf1", "ambient")]
    plain = list(csv.reader(io.StringIO(manifest_text(rows, with_split=False))))
    assert plain[0] == list(COLUMNS)
    assert plain[0][:3] == ["audio_file", "image_file", "category"]
    assert plain[1] == ["audio/w1.wav", "images/w1.jpg", "leaf", "probe_leaf1.bag", "probe",
                        "0.400000", "1.200000", "1", "auto"]
    assert plain[2][1] == "" and plain[2][2] == "ambient"
    split = assign_splits(rows, 0.5, seed=0)
    with_split = list(csv.reader(io.StringIO(manifest_text(split, with_split=True))))
    assert with_split[0] == [*COLUMNS, "split"]
    assert [line[-1] for line in with_split[1:]] == [r.split for r in split]


def test_remove_previous_deletes_only_listed_files_inside_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    (out / "audio").mkdir(parents=True)
    (out / "images").mkdir()
    listed = [out / "audio" / "w1.wav", out / "images" / "w1.jpg", out / "audio" / "w2.wav"]
    for path in listed:
        path.write_bytes(b"x")
    unlisted = out / "audio" / "mine.wav"
    unlisted.write_bytes(b"keep")
    outside = tmp_path / "outside.wav"
    outside.write_bytes(b"keep")
    text = manifest_text([_row(1, "a"), _row(2, "a")], with_split=False)
    # A hand-edited row pointing out of the folder, and one whose file is gone already.
    text += "../outside.wav,,leaf,a.bag,probe,0.000000,0.800000,0,auto\n"
    text += "audio/gone.wav,,leaf,a.bag,probe,0.000000,0.800000,0,auto\n"
    (out / MANIFEST).write_text(text, encoding="utf-8")

    remove_previous(out)

    assert not any(path.exists() for path in listed)
    assert not (out / MANIFEST).exists()
    assert unlisted.read_bytes() == b"keep" and outside.read_bytes() == b"keep"

"""``evaluate`` without a display saves its recordings where the user asked for output
(``--out``), or in the current folder, and replaces its own earlier ones: a second run in the
same folder is never refused for files the user did not name (what the user named, ``--save
DIR`` and the report files, stays protected: tests/cli/test_label_reading.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from constant_model import constant_features_model

from contact_viewer.cli import main
from contact_viewer.synthetic import BagTruth


@pytest.fixture
def headless(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """No display; a private cache and labels folder; an empty current folder."""
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    return here


def _recordings(folder: Path) -> set[str]:
    return {p.name for p in folder.glob("*.rrd")}


def test_two_headless_runs_in_one_folder_put_their_recordings_in_out(
        headless: Path, ros1_bag: BagTruth, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    model = constant_features_model(tmp_path / "always_ambient", "ambient")
    expected = {"synthetic_leaf1.rrd", "evaluation.rrd"}
    for run in ("first", "second"):
        out = tmp_path / f"report_{run}"
        assert main(["evaluate", str(ros1_bag.path), "--model", str(model), "--out",
                     str(out)]) == 0, capsys.readouterr().err
        err = capsys.readouterr().err
        assert "would overwrite" not in err
        assert f"saving .rrd files in {out}" in err
        assert _recordings(out) == expected and (out / "report.json").is_file()
        assert _recordings(headless) == set()  # nothing in the current folder


def test_without_out_the_recordings_in_the_current_folder_are_replaced(
        headless: Path, ros1_bag: BagTruth, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    model = constant_features_model(tmp_path / "always_ambient", "ambient")
    stamps = []
    for _ in range(2):
        assert main(["evaluate", str(ros1_bag.path), "--model", str(model)]) == 0, \
            capsys.readouterr().err
        assert "would overwrite" not in capsys.readouterr().err
        assert _recordings(headless) == {"synthetic_leaf1.rrd", "evaluation.rrd"}
        stamps.append((headless / "evaluation.rrd").stat().st_mtime_ns)
    assert stamps[1] != stamps[0]  # the second run's own recording


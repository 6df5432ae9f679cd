"""Files that are no bag, named to the commands: one line naming the file and what it is, exit
2, no traceback; an MCAP file under a ``.bag`` name or none reads as the MCAP it is."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from junk_files import JUNK_KINDS, junk_file

from contact_viewer.cli import main
from contact_viewer.synthetic import BagTruth

CLI = [sys.executable, "-m", "contact_viewer.cli"]


def _one_line(err: str, path: Path, said: str) -> None:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines == [f"contact-viewer: error: {path}: {said}"], err


@pytest.mark.parametrize("command", ["info", "view", "segment"])
@pytest.mark.parametrize("kind", JUNK_KINDS)
def test_junk_is_one_line_in_every_command(kind: str, command: str, ros1_bag: BagTruth,
                                           tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    path, said = junk_file(kind, ros1_bag.path, tmp_path)
    extra = {"info": [], "view": ["--save", str(tmp_path / "out")], "segment": []}[command]
    assert main([command, str(path), *extra]) == 2
    _one_line(capsys.readouterr().err, path, said)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no label file, no .rrd


@pytest.mark.parametrize("kind", JUNK_KINDS)
def test_junk_stops_annotate_before_serving(kind: str, ros1_bag: BagTruth,
                                            tmp_path: Path) -> None:
    path, said = junk_file(kind, ros1_bag.path, tmp_path)
    proc = subprocess.run([*CLI, "annotate", "--no-browser", str(path)], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    _one_line(proc.stderr, path, said)
    assert "http://" not in proc.stdout  # never served
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def _info(path: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    assert main(["info", "--json", str(path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert isinstance(summary, dict)
    return {k: summary[k] for k in ("duration_s", "topics", "audio", "images", "wrench")}


@pytest.mark.parametrize("name", ["take_twig1.bag", "take_twig1"])
def test_renamed_mcap_reads_like_the_original(name: str, mcap_bag: BagTruth, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    (mcap,) = mcap_bag.path.glob("*.mcap")
    renamed = tmp_path / name
    shutil.copy(mcap, renamed)
    original = _info(mcap, capsys)
    assert original["topics"] and original["audio"]
    assert _info(renamed, capsys) == original
    assert main(["segment", "--no-write", "--json", str(renamed)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert sum(s["contact"] for s in doc["segments"]) == len(mcap_bag.contacts_s)

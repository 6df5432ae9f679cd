"""Readings at the command line (issue 15): a rate no sound card records is refused at once;
a reading whose audio would last far longer than its messages span stops before the work,
naming the reading that fits, unless forced; the audio format of a bag without AudioInfo is
diagnosed (the hint names all three options, ``--audio-format auto`` finds the contacts), and
no warning asks for options already given.

The bag is the issue's: 44.1 kHz stereo F32LE with no AudioInfo (the robot recorder)."""

from __future__ import annotations

import json
import resource
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

CLI = str(Path(sys.executable).with_name("contact-viewer"))
RIGHT = "--audio-format F32LE --audio-rate 44100 --audio-channels 2"


def _run(*args: str | Path) -> tuple[subprocess.CompletedProcess[str], float]:
    """The command's result and the CPU seconds it used (a load-independent clock)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, timeout=300)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return proc, (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)


def _one_error_line(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("contact-viewer: error: ")
    return lines[0]


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    path = tmp_path_factory.mktemp("reading") / "robot_trunk1.bag"
    return write_bag(path, BagSpec(label="trunk", embodiment="robot", sample_rate=44100,
                                   channels=2, audio_format="F32LE", audio_info=False,
                                   duration_s=10.0, contacts=((2.0, 3.5), (6.0, 7.5)),
                                   image_encoding=None, seed=5))


def test_a_rate_no_sound_card_records_is_refused_at_once(bag: BagTruth, tmp_path: Path) -> None:
    """``--audio-rate 3`` once ran 86 s and wrote hours of "audio"; now it is one line with
    the reason, within a second (of CPU time) of the command's own start-up, before the bag
    is even opened, and nothing is written."""
    _, startup_s = _run("--version")
    out = tmp_path / "out.rrd"
    proc, used_s = _run("view", "--save", out, bag.path, "--audio-rate", "3")
    line = _one_error_line(proc)
    assert "audio_rate=3" in line and "1000 to 768000" in line and "sound card" in line
    assert used_s < startup_s + 1.0, (used_s, startup_s)
    assert not out.exists()
    missing = tmp_path / "missing.bag"
    assert "audio_rate=3" in _one_error_line(_run("view", "--save", out, missing,
                                                  "--audio-rate", "3")[0])


def test_a_misfit_reading_stops_before_the_work_unless_forced(bag: BagTruth,
                                                              tmp_path: Path) -> None:
    out = tmp_path / "out.rrd"
    proc, _ = _run("view", "--save", out, bag.path, "--audio-rate", "8000")
    line = _one_error_line(proc)
    assert str(bag.path) in line and "S16LE, 8000 Hz, 1 ch" in line
    assert f"the bytes fit {RIGHT}" in line and "--force-reading" in line
    assert not out.exists()

    proc, _ = _run("info", "--json", bag.path, "--audio-rate", "8000", "--force-reading")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["audio"]["sample_rate"] == 8000
    assert any("decoded audio lasts" in w and RIGHT in w for w in summary["warnings"])


def test_the_hint_names_the_full_reading(bag: BagTruth) -> None:
    """The defaults misfit (an error naming the reading); the old hint's "88200 Hz x 2 ch"
    fits the duration but decodes noise: its warning names the reading too."""
    line = _one_error_line(_run("info", bag.path)[0])
    assert f"the bytes fit {RIGHT}" in line
    proc, _ = _run("info", "--json", bag.path, "--audio-rate", "88200", "--audio-channels", "2")
    assert proc.returncode == 0, proc.stderr
    warnings: list[str] = json.loads(proc.stdout)["warnings"]
    assert any(f"they look like {RIGHT}" in w for w in warnings), warnings


def _contacts(summary: dict[str, Any]) -> list[tuple[float, float]]:
    return [(s["start_s"], s["end_s"]) for s in summary["segments"] if s["contact"]]


def test_auto_finds_the_contacts(bag: BagTruth) -> None:
    proc, _ = _run("segment", "--no-write", "--json", bag.path, "--audio-format", "auto")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    reading = summary["reading"]
    assert (reading["format"], reading["sample_rate_hz"], reading["channels"]) == (
        "F32LE", 44100, 2)
    assert f"/audio: no AudioInfo; --audio-format auto read it as {RIGHT}" in summary["warnings"]
    found = _contacts(summary)
    assert len(found) == len(bag.contacts_s), found
    for (start, end), (s, e) in zip(found, bag.contacts_s, strict=True):
        assert abs(start - s) < 0.1 and abs(end - e) < 0.1, found


def test_no_warning_asks_for_options_already_given(bag: BagTruth) -> None:
    proc, _ = _run("info", "--json", bag.path, *RIGHT.split())
    assert proc.returncode == 0, proc.stderr
    warnings = json.loads(proc.stdout)["warnings"]
    assert not [w for w in warnings if "--audio-" in w or "AudioInfo" in w], warnings
    assert "--audio-" not in proc.stderr

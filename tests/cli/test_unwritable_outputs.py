"""Every output a command writes, named where it cannot be written (under /proc, under a
regular file, in a read-only folder): one line naming it, exit 2, before any bag is read."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rerun  # noqa: F401  (imported before any timing: importing it is no work of a command)
from child_env import headless_env
from constant_model import constant_features_model

from contact_viewer.cli import main
from contact_viewer.synthetic import BagTruth

CLI = [sys.executable, "-m", "contact_viewer.cli"]

#: What an output is: a file the command writes, or a folder it writes files into.
FILE, FOLDER = "file", "folder"


def _unwritable(where: str, tmp_path: Path) -> Path:
    """A folder path that cannot be written, as ``where`` says."""
    if where == "proc":
        return Path("/proc/contact-viewer-test")
    if where == "under_a_file":
        (tmp_path / "a_file").write_text("a regular file\n")
        return tmp_path / "a_file" / "sub"
    assert where == "read_only"
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    return folder / "sub"


#: command -> (the output's kind, argv from (bag, output, model, labels CSV), in a child?).
#: tune and annotate would wait for a user were the output not refused: they run in a child
#: process with a timeout.
COMMANDS: dict[str, tuple[str, Callable[[Path, Path, Path, Path], list[str]], bool]] = {
    "dataset --out": (FOLDER, lambda b, o, m, c: ["dataset", str(b), "--out", str(o)], False),
    "train --out": (FOLDER, lambda b, o, m, c: ["train", str(b), "--kind", "features",
                                                "--out", str(o), "--epochs", "1",
                                                "--allow-missing-class"], False),
    "evaluate --out": (FOLDER, lambda b, o, m, c: ["evaluate", str(b), "--model", str(m),
                                                   "--no-viewer", "--out", str(o)], False),
    "evaluate --save": (FOLDER, lambda b, o, m, c: ["evaluate", str(b), "--model", str(m),
                                                    "--save", str(o)], False),
    "view --save FILE": (FILE, lambda b, o, m, c: ["view", str(b), "--save", str(o)], False),
    "view --save DIR": (FOLDER, lambda b, o, m, c: ["view", str(b), str(b), "--save", str(o)],
                        False),
    "labels export -o": (FILE, lambda b, o, m, c: ["labels", "export", str(b), "-o", str(o)],
                         False),
    "labels import --labels-dir": (FOLDER, lambda b, o, m, c: [
        "labels", "import", str(c), "--bag", str(b), "--labels-dir", str(o)], False),
    "segment --labels-dir": (FOLDER, lambda b, o, m, c: ["segment", str(b), "--labels-dir",
                                                         str(o)], False),
    "embed cache": (FOLDER, lambda b, o, m, c: ["embed", str(b), "--ast", str(m)], False),
    "tune --save": (FILE, lambda b, o, m, c: ["tune", str(b), "--save", str(o)], True),
    "tune --labels-dir": (FOLDER, lambda b, o, m, c: [
        "tune", str(b), "--labels-dir", str(o), "--save", str(c.with_suffix(".rrd"))], True),
    "annotate --labels-dir": (FOLDER, lambda b, o, m, c: [
        "annotate", "--no-browser", str(b), "--labels-dir", str(o)], True),
}


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return constant_features_model(tmp_path_factory.mktemp("models") / "always_ambient",
                                   "ambient")


@pytest.fixture(scope="module")
def labels_csv(ros1_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A CSV of the bag's intervals, as ``labels export`` writes it."""
    csv = tmp_path_factory.mktemp("csv") / "intervals.csv"
    assert main(["labels", "export", str(ros1_bag.path), "-o", str(csv)]) == 0
    return csv


@pytest.mark.parametrize("where", ["proc", "under_a_file", "read_only"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_unwritable_output_is_one_line_before_any_work(
        command: str, where: str, ros1_bag: BagTruth, model: Path, labels_csv: Path,
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capfd: pytest.CaptureFixture[str]) -> None:
    if where == "read_only" and os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    kind, argv_of, child = COMMANDS[command]
    folder = _unwritable(where, tmp_path)
    out = folder / ("out.rrd" if command.startswith(("view", "tune")) else "out.csv") \
        if kind == FILE else folder
    # The labels folder and the cache are this test's own, the current folder empty.
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.chdir(home)
    monkeypatch.setenv("XDG_DATA_HOME", str(home / "xdg"))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(out if command == "embed cache"
                                                   else home / "cache"))
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    argv = argv_of(ros1_bag.path, out, model, labels_csv)
    capfd.readouterr()
    started = time.perf_counter()
    if child:
        proc = subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=60,
                              stdin=subprocess.DEVNULL, env=headless_env(home / "xdg"))
        status, err = proc.returncode, proc.stderr
        took = None  # a child's start-up (imports) is no measure of the work
    else:
        status = main(argv)
        took = time.perf_counter() - started
        err = capfd.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err  # no bag was reported on: none was read
    assert lines[0].startswith(f"contact-viewer: error: {out}: cannot be written: "), lines
    assert status == 2
    # The time is printed, not asserted (a timed assertion failed at 0.52 s on a slow CI
    # machine); that no work came first is what the lines above and below check: no bag
    # reported on, nothing written anywhere.
    print(f"{command} [{where}]: {'child' if took is None else f'{took * 1000:.0f} ms'}")
    written = [p for p in home.rglob("*") if p.is_file()]
    assert written == [], written  # no label file, recording or cache entry anywhere

"""The README's script example runs as written: its python block, taken from README.md, is
run on a real robot bag (tests/support/command_bags) in a temporary folder; it segments the bag
and saves its recording, and both hold the planted contacts. So the example cannot rot."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from command_bags import (
    CONTACTS,
    assert_planted,
    audio_bins,
    contact_lane,
    robot_spec,
    waveform_bins,
)

from contact_viewer.synthetic import write_bag

README = Path(__file__).resolve().parents[1] / "README.md"


def script_example() -> str:
    """The python block of the README's ``## Script example`` section."""
    section = README.read_text(encoding="utf-8").split("\n## Script example\n", 1)[1]
    section = section.split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the script example is one python block"
    return str(blocks[0])


def test_the_example_is_one_import_of_the_package_and_a_few_lines() -> None:
    code = script_example()
    imports = [line for line in code.splitlines() if line.startswith(("import ", "from "))]
    assert [line for line in imports if "contact_viewer" in line] == [
        "import contact_viewer as cv"]
    assert set(imports) <= {"import contact_viewer as cv", "from pathlib import Path"}
    statements = [line for line in code.splitlines()
                  if line and not line.startswith((" ", "import ", "from "))]
    assert len(statements) <= 5, statements


def test_the_readme_script_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "data" / "robot").mkdir(parents=True)
    truth = write_bag(tmp_path / "data" / "robot" / "run_trunk1.bag", robot_spec("trunk"))
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    exec(compile(script_example(), f"{README}:script example", "exec"), namespace)

    run, shown = namespace["run"], namespace["shown"]
    [result] = run.results  # type: ignore[attr-defined]
    assert result.bag.resolve() == truth.path.resolve() and result.status == "new"
    assert result.label_file.is_file()
    assert_planted([(s.start_s, s.end_s) for s in result.segments if s.contact])
    assert [Path(p) for p in shown.recordings] == [Path("run.rrd")]  # type: ignore[attr-defined]
    rrd = tmp_path / "run.rrd"
    assert_planted(contact_lane(rrd, truth.start_ns), CONTACTS)
    assert waveform_bins(rrd, truth) == audio_bins(truth)  # every millisecond of the audio

"""The test environment is reproducible: constraints.txt pins every package the tests and
linters need, README command 2 (and so CI) installs with it, command 1 does not."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s=;]+)$")


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _pins() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if not line or line.startswith("#"):
            continue
        match = PIN.match(line)
        assert match, f"constraints.txt: {line!r} is not an exact pin (name==version)"
        name = _canonical(match.group(1))
        assert name not in pins, f"constraints.txt pins {name} twice"
        pins[name] = match.group(2)
    return pins


def _requirement_name(requirement: str) -> str:
    return _canonical(re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0])


def test_every_declared_dependency_and_tool_is_pinned_exactly() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in ("test", "model", "distributed"):
        declared += project["optional-dependencies"][extra]
    pins = _pins()
    missing = sorted({_requirement_name(r) for r in declared} - set(pins))
    assert not missing, f"constraints.txt does not pin {missing}"
    # The tools whose verdicts change between releases, named so a refresh cannot drop them.
    for tool in ("ruff", "mypy", "pytest", "hypothesis", "numpy", "rerun-sdk", "torch",
                 "torchvision", "setuptools"):
        assert tool in pins, tool
    assert "contact-viewer" not in pins, "the project itself is installed from the tree"


def test_readme_test_command_installs_with_the_constraints_and_the_demo_does_not() -> None:
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    demo, tests = (line for block in blocks for line in block.splitlines()
                   if line and not line.startswith("#"))
    assert "pip install -c constraints.txt -e '.[test,model,distributed]'" in tests
    assert "constraints" not in demo
    assert "scripts/refresh_constraints.sh" in (ROOT / "README.md").read_text()


def test_refresh_script_rewrites_only_after_the_checks_pass() -> None:
    script = (ROOT / "scripts" / "refresh_constraints.sh").read_text()
    assert "set -euo pipefail" in script
    checks = [script.index(f'"$scratch/venv/bin/{tool}"') for tool in ("ruff", "mypy", "pytest")]
    assert checks == sorted(checks)
    assert max(checks) < script.index("> constraints.txt.new")

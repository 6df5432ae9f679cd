"""Every third-party package imported anywhere (also lazily, inside functions) is declared in
pyproject.toml: the product's in the core dependencies or the ``model`` or ``distributed``
extra, the tests' and benchmarks' there or in the ``test`` extra. A package that only arrives
with another one (scipy with librosa, lz4 with rosbags) breaks the day that one drops it."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Our own top-level modules (the package, the layouts, test helpers in tests/support, the
#: benchmarks, which import each other by name).
LOCAL = {"contact_viewer", "blueprints", "conftest",
         *(p.stem for p in (ROOT / "tests" / "support").glob("*.py")),
         *(p.stem for p in (ROOT / "benchmarks").glob("*.py"))}


def _imports(folder: Path) -> dict[str, set[str]]:
    """Top-level module name -> names of the files importing it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in LOCAL | {"__future__"}:
                    found.setdefault(top, set()).add(path.name)
    return found


def _declared() -> dict[str, set[str]]:
    """Group (``core`` or an extra's name) -> normalised distribution names."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]

    def names(reqs: list[str]) -> set[str]:
        return {_normal(re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0]) for r in reqs}

    groups = {"core": names(project["dependencies"])}
    groups |= {k: names(v) for k, v in project.get("optional-dependencies", {}).items()}
    return groups


def _normal(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


def _undeclared(folders: tuple[str, ...], allowed: tuple[str, ...]) -> list[str]:
    declared = set().union(*(_declared()[g] for g in allowed))
    dists = packages_distributions()
    problems = []
    for folder in folders:
        for module, files in sorted(_imports(ROOT / folder).items()):
            if module not in dists:
                problems.append(f"{module} (not installed; imported by {sorted(files)[0]})")
            elif not {_normal(d) for d in dists[module]} & declared:
                problems.append(f"{module} (distribution {', '.join(dists[module])}; imported "
                                f"by {', '.join(sorted(files)[:3])})")
    return problems


def test_product_imports_are_declared() -> None:
    assert _undeclared(("contact_viewer", "blueprints"),
                       ("core", "model", "distributed", "annotate")) == []


@pytest.mark.parametrize("folder", ["tests", "benchmarks", "examples"])
def test_test_and_benchmark_imports_are_declared(folder: str) -> None:
    if not (ROOT / folder).is_dir():
        pytest.skip(f"no {folder}/")
    assert _undeclared((folder,), ("core", "model", "distributed", "test")) == []


def test_the_check_sees_lazy_and_undeclared_imports(tmp_path: Path) -> None:
    """The scan finds an import inside a function, and a package pyproject does not name."""
    probe = tmp_path / "mod.py"
    probe.write_text("def f():\n    import lz4.frame\n    from scipy import fft\n")
    found = _imports(tmp_path)
    assert set(found) == {"lz4", "scipy"}
    assert "scipy" in _declared()["core"] and "pytest" not in _declared()["core"]

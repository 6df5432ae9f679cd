"""The package's floors hold (issue 8): a module imports only its own floor or those below,
``blueprints`` never imports the viewer, label files never import streams; errors keep their
causes; the nanosecond constant is defined once. Read from the source (ast, lazy imports
inside functions too), so a new import that breaks a rule fails here with its file named."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Floor of each part, bottom (0) to top. docs/architecture.md's floor table is this
#: (tests/test_docs.py keeps the two equal).
FLOORS: dict[str, int] = {
    "version": 0, "lazy": 0,  # the version, and the lazy names a package gives (PEP 562)
    "errors": 1, "units": 1, "fsio": 1, "stopping": 1,
    "bag": 2,
    "streams": 3,
    "signals": 4, "segments": 4, "synthetic": 4,
    "labels": 5,
    "session": 6, "config": 6,
    "model": 7,
    "viewer": 8, "blueprints": 8,
    "annotate": 9,  # the page server: the tune session and the viewer, served to a browser
    "commands": 10,
    "cli": 11, "__main__": 11, "notebook": 11,
    "contact_viewer": 12,  # the package root: the front door (``import contact_viewer as cv``)
}
#: Imports a floor rule alone would allow but the design does not: (from, to, why).
FORBIDDEN: tuple[tuple[str, str, str], ...] = (
    ("blueprints", "viewer", "the viewer imports the layouts, never the other way"),
    ("labels", "streams", "label files are files only"),
    ("signals", "segments", "signals are the pure numpy floor segments build on"),
)


def _part(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "blueprints":
        return "blueprints"
    if parts[0] != "contact_viewer":
        return None
    return parts[1] if len(parts) > 1 else "contact_viewer"


def _sources() -> Iterator[tuple[Path, str]]:
    for folder in ("contact_viewer", "blueprints"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("").parts
            if rel[0] == "blueprints":
                yield path, "blueprints"
            else:  # contact_viewer/<part>/... or contact_viewer/<part>.py
                yield path, "contact_viewer" if rel[1] == "__init__" else rel[1]


def _imports(path: Path) -> Iterator[tuple[int, str]]:
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # ``from contact_viewer import errors`` imports contact_viewer.errors.
            if node.module in ("contact_viewer", "blueprints"):
                for alias in node.names:
                    yield node.lineno, f"{node.module}.{alias.name}"
            else:
                yield node.lineno, node.module


def _edges() -> Iterator[tuple[str, str, str]]:
    """(from part, to part, 'file:line') for every import between two parts."""
    for path, part in _sources():
        for line, module in _imports(path):
            target = _part(module)
            if target is not None and target != part:
                yield part, target, f"{path.relative_to(ROOT)}:{line}"


def test_every_part_has_a_floor() -> None:
    parts = {part for _, part in _sources()}
    assert parts - set(FLOORS) == set(), "give the new part a floor in FLOORS (and docs/architecture.md)"


def test_imports_go_down_or_sideways() -> None:
    upward = [f"{where}: {src} (floor {FLOORS[src]}) imports {dst} (floor {FLOORS[dst]})"
              for src, dst, where in _edges()
              if src in FLOORS and dst in FLOORS and FLOORS[dst] > FLOORS[src]]
    assert upward == []


@pytest.mark.parametrize(("src", "dst", "why"), FORBIDDEN)
def test_forbidden_imports(src: str, dst: str, why: str) -> None:
    found = [where for s, d, where in _edges() if (s, d) == (src, dst)]
    assert found == [], f"{src} must not import {dst} ({why})"


def test_no_cycle_between_parts() -> None:
    graph: dict[str, set[str]] = {}
    for src, dst, _ in _edges():
        graph.setdefault(src, set()).add(dst)
    seen: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(node: str, trail: list[str]) -> list[str] | None:
        seen[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if seen.get(nxt) == 1:
                return [*trail, node, nxt]
            if nxt not in seen and (cycle := visit(nxt, [*trail, node])):
                return cycle
        seen[node] = 2
        return None

    cycles = [c for part in sorted(graph) if part not in seen and (c := visit(part, []))]
    assert cycles == []


def test_causes_are_kept() -> None:
    """No ``raise ... from None``: the cause of an error is what --debug shows."""
    dropped = [f"{path.relative_to(ROOT)}:{node.lineno}" for path, _ in _sources()
               for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
               if isinstance(node, ast.Raise) and isinstance(node.cause, ast.Constant)
               and node.cause.value is None]
    assert dropped == []


def test_nanoseconds_per_second_defined_once() -> None:
    """10**9 (ns per second) is written in units.py only; everything else uses NS_PER_S."""
    literals = [str(path.relative_to(ROOT)) for path, _ in _sources()
                for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                if isinstance(node, ast.Constant) and type(node.value) in (int, float)
                and node.value == 10**9]
    assert literals == ["contact_viewer/units.py"]


def test_the_scan_sees_a_lazy_upward_import(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from contact_viewer.viewer import log\n"
                     "    from contact_viewer import errors\n")
    assert [m for _, m in _imports(probe)] == ["contact_viewer.viewer",
                                                "contact_viewer.errors"]
    assert _part("contact_viewer.viewer") == "viewer" and _part("numpy") is None


def _module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _file_graph() -> dict[str, set[str]]:
    """Module -> the modules of this project it imports (lazy, TYPE_CHECKING and all)."""
    modules = {_module_of(path): path for path, _ in _sources()}
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # ``from pkg import mod`` imports the module pkg.mod when there is one.
                targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                           else node.module for a in node.names]
            graph[name] |= {t for t in targets if t in modules and t != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    done: set[str] = set()

    def visit(node: str, trail: list[str]) -> list[str] | None:
        if node in trail:
            return [*trail[trail.index(node):], node]
        if node in done:
            return None
        for nxt in sorted(graph[node]):
            if cycle := visit(nxt, [*trail, node]):
                return cycle
        done.add(node)
        return None

    return [c for name in sorted(graph) if (c := visit(name, []))]


def test_no_import_cycle_between_files() -> None:
    assert _cycles(_file_graph()) == []


def test_the_file_scan_sees_a_cycle() -> None:
    """Not blind: commands.common imports commands.progress, so progress importing common
    back (as it once did, common's side under TYPE_CHECKING) is a cycle."""
    graph = _file_graph()
    assert "contact_viewer.commands.progress" in graph["contact_viewer.commands.common"]
    graph["contact_viewer.commands.progress"].add("contact_viewer.commands.common")
    assert _cycles(graph)

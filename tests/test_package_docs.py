"""What the package docstrings say that the code can check: the front door's drawing of the
floors is tests/test_layers.py's ``FLOORS``, and rerun is imported where ``viewer``'s
docstring says (viewer and blueprints; outside them only by the two commands that make a
recording). Read from the source (ast), lazy imports too."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import contact_viewer

ROOT = Path(__file__).resolve().parents[1]


def _floors() -> dict[str, int]:
    spec = importlib.util.spec_from_file_location("_layers", ROOT / "tests" / "test_layers.py")
    assert spec is not None and spec.loader is not None
    layers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(layers)
    return dict(layers.FLOORS)


def drawn_floors(doc: str) -> list[set[str]]:
    """The parts of each floor in the docstring's ``a, b -> c -> ...`` drawing, bottom first."""
    block = doc.split("bottom to top", 1)[1].split("::", 1)[1].split("\n\n")[1]
    return [{part.strip() for part in floor.split(",")}
            for floor in " ".join(block.split()).split("->")]


def test_the_front_doors_drawing_is_the_floors() -> None:
    floors = _floors()
    expected = [{p for p, f in floors.items() if f == level}
                for level in sorted(set(floors.values()))]
    assert drawn_floors(contact_viewer.__doc__ or "") == expected


def test_a_floor_drawn_out_of_order_is_seen() -> None:
    drawn = drawn_floors("bottom to top::\n\n    bag -> streams, labels\n        -> cli\n\nmore")
    assert drawn == [{"bag"}, {"streams", "labels"}, {"cli"}]


def rerun_importers() -> set[str]:
    """Files of the product importing rerun (``import rerun``, ``from rerun... import``)."""
    found = set()
    for folder in ("contact_viewer", "blueprints"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                         else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                if any(n == "rerun" or n.startswith("rerun.") for n in names):
                    found.add(path.relative_to(ROOT).as_posix())
    return found


def test_rerun_is_imported_where_the_viewer_docstring_says() -> None:
    importers = rerun_importers()
    assert any(p.startswith("contact_viewer/viewer/") for p in importers)
    outside = {p for p in importers
               if not p.startswith(("contact_viewer/viewer/", "blueprints/"))}
    assert outside == {"contact_viewer/commands/annotate.py", "contact_viewer/commands/tune.py"}
    from contact_viewer import viewer

    assert all(f"``commands.{Path(p).stem}``" in (viewer.__doc__ or "") for p in outside)

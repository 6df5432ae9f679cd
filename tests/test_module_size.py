"""No product module over ``LIMIT`` lines without a reason (issue 8): a longer one says at the
top of its module docstring why it reads best whole, with the words ``on purpose``. A module
that outgrows the limit is split along its jobs instead (e.g. ``labels/formats/``)."""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Lines a product module may have without stating why.
LIMIT = 500


def _unexplained(paths: Iterable[Path]) -> list[str]:
    """'path: N lines' of each module over LIMIT lines whose docstring gives no reason."""
    out = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        lines = text.count("\n")
        doc = ast.get_docstring(ast.parse(text, str(path))) or ""
        if lines > LIMIT and "on purpose" not in doc:
            out.append(f"{path.name}: {lines} lines")
    return out


def test_long_modules_say_why() -> None:
    paths = [p for folder in ("contact_viewer", "blueprints")
             for p in sorted((ROOT / folder).rglob("*.py"))]
    assert len(paths) > 50  # the scan sees the package
    assert _unexplained(paths) == [], (
        "split these along their jobs, or say at the top of the module docstring why each "
        "reads best whole ('... on purpose: ...')")


def test_the_check_names_a_long_module_without_a_reason(tmp_path: Path) -> None:
    body = "x = 1\n" * LIMIT
    (tmp_path / "plain.py").write_text('"""A module."""\n' + body)
    (tmp_path / "explained.py").write_text('"""One algorithm, this long on purpose."""\n' + body)
    (tmp_path / "short.py").write_text('"""A module."""\n' + body[:-6])
    assert _unexplained(sorted(tmp_path.glob("*.py"))) == [f"plain.py: {LIMIT + 1} lines"]

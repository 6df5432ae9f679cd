"""The documentation holds together: every relative link and picture of README.md,
docs/*.md and benchmarks/README.md points to a file that is there (and to a heading that is
there, for ``#anchor`` links), and docs/architecture.md's floor table is the ``FLOORS`` of
tests/test_layers.py, both parsed, so a floor moved in one and not the other fails here."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = ROOT / "docs" / "architecture.md"
LAYERS = ROOT / "tests" / "test_layers.py"

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.M | re.S)
_CODE_SPAN = re.compile(r"(`+)(?!`).*?(?<!`)\1(?!`)", re.S)
#: ``[text](target)`` and ``![alt](target)``; the target up to a space (a title) or ``)``.
_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t#]*$", re.M)


def documents() -> list[Path]:
    """The Markdown files whose links are checked."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
            ROOT / "benchmarks" / "README.md"]


def _prose(text: str) -> str:
    """The text without fenced blocks and code spans (a ``[x](y)`` there is not a link)."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text only
    return re.sub(r"[^\w\- ]", "", text.lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file (a repeated heading gets ``-1``, ``-2``...)."""
    seen: dict[str, int] = {}
    found: set[str] = set()
    for match in _HEADING.finditer(_FENCE.sub("", path.read_text(encoding="utf-8"))):
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        found.add(base if count == 0 else f"{base}-{count}")
    return found


def broken_links(path: Path) -> list[str]:
    """``file: target (why)`` for every relative link of ``path`` that leads nowhere."""
    broken: list[str] = []
    for target in _LINK.findall(_prose(path.read_text(encoding="utf-8"))):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:, ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        name = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        if not dest.exists():
            broken.append(f"{name}: {target} (no such file)")
        elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            broken.append(f"{name}: {target} (no heading #{anchor} in {dest.name})")
    return broken


def test_every_relative_link_and_picture_points_to_something_there() -> None:
    links = sum(len(_LINK.findall(_prose(p.read_text(encoding="utf-8")))) for p in documents())
    assert links > 30, links  # the parser finds the links (README alone has a dozen)
    assert [b for p in documents() for b in broken_links(p)] == []


def test_the_link_check_finds_a_missing_file_a_missing_heading_and_skips_code(
        tmp_path: Path) -> None:
    (tmp_path / "there.md").write_text("# A title: with `code`\n\n## Twice\n\n## Twice\n")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](there.md#a-title-with-code) [ok](there.md#twice-1) ![pic](there.md)\n"
        "[gone](missing.md) [no heading](there.md#nowhere) [self](#none) [web](https://x.org)\n"
        "`[code](not-a-link.md)`\n\n```text\n[block](nor-this.md)\n```\n")
    assert broken_links(page) == [
        f"{page}: missing.md (no such file)",
        f"{page}: there.md#nowhere (no heading #nowhere in there.md)",
        f"{page}: #none (no heading #none in page.md)",
    ]


def layer_floors() -> dict[str, int]:
    """``FLOORS`` of tests/test_layers.py, read from its source."""
    for node in ast.walk(ast.parse(LAYERS.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and node.target.id == "FLOORS" and node.value is not None):
            floors = ast.literal_eval(node.value)
            assert isinstance(floors, dict)
            return {str(k): int(v) for k, v in floors.items()}
    raise AssertionError(f"{LAYERS} has no FLOORS")


def documented_floors(text: str) -> list[tuple[str, int]]:
    """(part, floor) for every part in the ``## Floors`` table, in the table's order."""
    section = text.split("\n## Floors\n", 1)[1].split("\n## ", 1)[0]
    pairs: list[tuple[str, int]] = []
    for floor, cells in re.findall(r"^\| (\d+) \| (.+?) \|$", section, re.M):
        pairs += [(part, int(floor)) for part in re.findall(r"`([^`]+)`", cells)]
    return pairs


def floor_differences(documented: list[tuple[str, int]], code: dict[str, int]) -> list[str]:
    """What differs between the documented floors and the code's, in words."""
    problems = [f"{part} is listed twice" for part in sorted(
        {p for p, _ in documented if [q for q, _ in documented].count(p) > 1})]
    doc = dict(documented)
    problems += [f"{part}: floor {doc.get(part)} in docs/architecture.md, "
                 f"{code.get(part)} in tests/test_layers.py"
                 for part in sorted(doc.keys() | code.keys()) if doc.get(part) != code.get(part)]
    floors = [f for _, f in documented]
    if floors != sorted(floors):
        problems.append("the table's floors are not in order, bottom (0) first")
    return problems


def test_the_architecture_page_lists_the_floors_of_the_layer_test() -> None:
    documented = documented_floors(ARCHITECTURE.read_text(encoding="utf-8"))
    assert len(documented) >= 10, documented
    assert floor_differences(documented, layer_floors()) == []


def test_a_floor_moved_in_one_place_only_is_a_difference() -> None:
    code = layer_floors()
    documented = documented_floors(ARCHITECTURE.read_text(encoding="utf-8"))
    last, floor = documented[-1]
    assert floor_differences([*documented[:-1], (last, floor + 1)], code) == [
        f"{last}: floor {floor + 1} in docs/architecture.md, {floor} in tests/test_layers.py"]
    assert floor_differences(documented[::-1], code) == [
        "the table's floors are not in order, bottom (0) first"]
    assert floor_differences(documented[1:], code) == [
        f"{documented[0][0]}: floor None in docs/architecture.md, "
        f"{documented[0][1]} in tests/test_layers.py"]


def test_the_readme_stays_a_front_page() -> None:
    # Issue 18: what it is, the two commands, pictures, commands, a script, links; reference
    # goes to docs/ and figures to benchmarks/README.md.
    lines = (ROOT / "README.md").read_text(encoding="utf-8").count("\n")
    assert lines < 250, f"README.md has {lines} lines: move reference text to a docs/ page"

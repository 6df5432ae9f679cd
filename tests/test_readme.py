"""The README's promises that a test can hold: CI runs its test command; the tables of its
reference pages (docs/entity-layout.md, docs/segmentation.md) match the code."""

from __future__ import annotations

import re
from pathlib import Path

from blueprints import paths
from contact_viewer.segments.params import PRESETS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
ENTITIES = (ROOT / "docs" / "entity-layout.md").read_text()
SEGMENTATION = (ROOT / "docs" / "segmentation.md").read_text()


def _commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    return [line for block in blocks for line in block.splitlines()
            if line and not line.startswith("#")]


def test_readme_has_two_setup_commands_and_ci_runs_the_test_one() -> None:
    commands = _commands()
    assert len(commands) == 2, commands
    demo, tests = commands
    assert "contact-viewer demo" in demo and "pip install -e ." in demo
    assert tests.endswith(".venv/bin/pytest")
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci, "CI must run the README's test command verbatim"


def test_the_entity_page_lists_every_entity_path() -> None:
    for path, _ in paths.LAYOUT + paths.MODEL_LAYOUT:
        if path.startswith(paths.CAMERA_ROOT):
            continue  # one per camera topic, documented as /camera/<topic>
        if path.startswith(paths.MODEL_PROBABILITIES):
            path = f"{paths.MODEL_PROBABILITIES}/<class>"
        assert f"`{path}`" in ENTITIES, path
    for path, _ in paths.TUNE_LAYOUT:
        assert f"`{path}`" in ENTITIES, path


def test_the_segmentation_page_preset_table_matches_the_code() -> None:
    rows = {m.group(1): m.groups()[1:] for m in re.finditer(
        r"^\| (\w+)(?: \([^)]*\))? \|[^|]*\| ([\d.]+) \| ([\d.]+) \|", SEGMENTATION, re.M)}
    for name in ("alpha_offset", "beta_factor", "delta_min_s", "gamma_squeeze_s",
                 "smoothing_s", "min_contrast", "frame_length", "hop_length"):
        paper, tree = rows[name]
        assert float(paper) == getattr(PRESETS["paper"], name), name
        assert float(tree) == getattr(PRESETS["tree_classifier"], name), name

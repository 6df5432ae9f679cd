"""Start-up stays light: `--help` and the command table import no heavy library."""

from __future__ import annotations

import subprocess
import sys

from contact_viewer.cli import common as cli_common
from contact_viewer.cli import labels as labels_cli
from contact_viewer.commands.labels_io import EXPORT_SUFFIXES
from contact_viewer.labels.formats import FORMATS
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES

HEAVY = ("numpy", "rerun", "librosa", "torch", "transformers", "timm", "rosbags", "scipy")


def test_help_imports_nothing_heavy() -> None:
    code = ("import sys; from contact_viewer.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "[]", f"--help imported {out}"


def test_every_subcommand_help_is_light() -> None:
    from contact_viewer.cli import COMMANDS

    names = [name for module in COMMANDS for name in module.NAMES]
    code = ("import sys; from contact_viewer.cli import main\n"
            f"for name in {names!r}:\n"
            "    try:\n        main([name, '--help'])\n    except SystemExit:\n        pass\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "[]", f"subcommand --help imported {out}"


def test_cli_names_match_the_library() -> None:
    """The names the CLI writes out for ``--help`` (no numpy there) are the library's."""
    assert labels_cli.FORMATS == FORMATS
    assert labels_cli.EXPORT_SUFFIXES == EXPORT_SUFFIXES
    assert cli_common.WINDOW_RULES == WINDOW_RULES
    assert cli_common.DEFAULT_WINDOW_RULE == DEFAULT_WINDOW_RULE


def test_nothing_below_the_cli_reads_argparse() -> None:
    """The commands take typed settings: argparse (and its Namespace) stays in cli/."""
    import ast
    from pathlib import Path

    import contact_viewer

    root = Path(contact_viewer.__file__).parent
    offenders = []
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).parts[0] == "cli":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for alias in node.names}
        names |= {node.module for node in ast.walk(tree)
                  if isinstance(node, ast.ImportFrom) and node.module}
        if "argparse" in names or "Namespace" in {n.id for n in ast.walk(tree)
                                                  if isinstance(n, ast.Name)}:
            offenders.append(str(path.relative_to(root)))
    assert offenders == []

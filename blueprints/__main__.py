"""Save every layout as ``blueprints/NAME.rbl`` (for ``rerun rec.rrd blueprints/NAME.rbl``)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING

from blueprints import LAYOUTS
from blueprints.paths import APP_ID
from contact_viewer.fsio import atomic_write_file

if TYPE_CHECKING:
    import rerun.blueprint as rrb


def _save(blueprint: rrb.Blueprint, path: Path) -> None:
    blueprint.save(APP_ID, str(path))


def main() -> None:
    here = Path(__file__).parent
    for name, layout in LAYOUTS.items():
        out = here / f"{name}.rbl"
        atomic_write_file(out, functools.partial(_save, layout()))
        print(out)


if __name__ == "__main__":
    main()

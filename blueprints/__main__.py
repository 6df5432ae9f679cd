"""Save every layout as ``blueprints/NAME.rbl`` (for ``rerun rec.rrd blueprints/NAME.rbl``)."""

from __future__ import annotations

from pathlib import Path

from blueprints import LAYOUTS
from contact_viewer.fsio import atomic_write_file
from contact_viewer.viewer.paths import APP_ID


def main() -> None:
    here = Path(__file__).parent
    for name, layout in LAYOUTS.items():
        out = here / f"{name}.rbl"
        blueprint = layout()
        atomic_write_file(out, lambda tmp, bp=blueprint: bp.save(APP_ID, str(tmp)))
        print(out)


if __name__ == "__main__":
    main()

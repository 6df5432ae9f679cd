"""Save every layout as ``blueprints/NAME.rbl`` (for ``rerun rec.rrd blueprints/NAME.rbl``)."""

from __future__ import annotations

from pathlib import Path

from blueprints import LAYOUTS
from contact_viewer.viewer.paths import APP_ID


def main() -> None:
    here = Path(__file__).parent
    for name, layout in LAYOUTS.items():
        out = here / f"{name}.rbl"
        layout().save(APP_ID, str(out))
        print(out)


if __name__ == "__main__":
    main()

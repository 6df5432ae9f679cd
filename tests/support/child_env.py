"""The environment of a command started as a user on a machine with no screen would start it."""

from __future__ import annotations

import os
from pathlib import Path


def headless_env(data_home: Path | None = None) -> dict[str, str]:
    """This process's environment without ``DISPLAY`` / ``WAYLAND_DISPLAY`` (so a command
    saves or serves instead of opening a native viewer), its output unbuffered (read as it
    comes); with ``data_home``, ``XDG_DATA_HOME`` there (a private default labels folder)."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONUNBUFFERED"] = "1"
    if data_home is not None:
        env["XDG_DATA_HOME"] = str(data_home)
    return env

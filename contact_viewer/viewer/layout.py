"""The layout a recording is shown with: a named blueprint (``blueprints/``) or a .rbl file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import rerun as rr

from blueprints import paths
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.errors import ConfigError


def resolve_blueprint(name: str, cameras: list[str], *, model: bool = False) -> Any:
    """The layout ``name`` for these camera entities, or None for a .rbl file (sent as a
    file, see :func:`layout_sender`).

    Raises:
        ConfigError: an unknown name, or a .rbl file that does not exist.
    """
    import blueprints

    if name.endswith(".rbl"):
        if not Path(name).is_file():
            raise ConfigError("blueprint file not found", path=name)
        return None
    try:
        return blueprints.build(name, cameras, model=model)
    except KeyError as err:
        raise ConfigError(f"unknown blueprint {name!r}; known: "
                          f"{', '.join(blueprints.LAYOUTS)} or a .rbl file") from err


def layout_sender(rec: rr.RecordingStream, blueprint: str, *, model: bool = False
                  ) -> Callable[[StreamRoles], None]:
    """A ``roles_sink`` that sends the layout ``blueprint`` (a name or a .rbl file) for the
    bag's cameras, once the reader knows them; ``model`` adds the prediction views."""

    def send_layout(roles: StreamRoles) -> None:
        cameras = [paths.camera(t) for t in roles.cameras]
        layout = resolve_blueprint(blueprint, cameras, model=model)
        if layout is None:
            rec.log_file_from_path(Path(blueprint))
        else:
            rec.send_blueprint(layout, make_active=True, make_default=True)

    return send_layout

"""The Rerun web viewer's files: ``widget.js`` (an ES module) and ``re_viewer_bg.wasm``.

They come from the ``rerun-notebook`` package of the same Rerun version (the ``annotate``
extra). The package is found, not imported: importing it would start Jupyter's widget
machinery.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from contact_viewer.errors import ConfigError

#: The files the page needs from the package's ``static`` folder.
VIEWER_FILES: tuple[str, ...] = ("widget.js", "re_viewer_bg.wasm")

#: What to install when they are missing.
INSTALL_HINT = "pip install 'contact-viewer[annotate]' (the rerun-notebook package)"


def viewer_static_dir() -> Path:
    """The folder holding ``widget.js`` and ``re_viewer_bg.wasm``.

    Raises:
        ConfigError: ``rerun-notebook`` is not installed, or its files are missing.
    """
    spec = importlib.util.find_spec("rerun_notebook")
    if spec is None or not spec.submodule_search_locations:
        raise ConfigError(f"the web viewer is not installed: {INSTALL_HINT}")
    folder = Path(next(iter(spec.submodule_search_locations))) / "static"
    missing = [name for name in VIEWER_FILES if not (folder / name).is_file()]
    if missing:
        raise ConfigError(f"{folder}: the web viewer's {', '.join(missing)} missing; reinstall: "
                          f"{INSTALL_HINT}")
    return folder


#: The page's own files (HTML, JavaScript, CSS), shipped in this package.
PAGE_DIR = Path(__file__).resolve().parent / "static"

#: The page's files a request may name under ``static/``: the page, its editing strip
#: (``strip.js``, an ES module page.js imports) and the style sheet.
PAGE_FILES: tuple[str, ...] = ("page.js", "strip.js", "page.css")

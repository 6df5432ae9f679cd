"""The annotate page inside Jupyter: ``from contact_viewer.notebook import annotate``.

``annotate("bag.bag")`` serves the same page as ``contact-viewer annotate`` (127.0.0.1, a
token in its URL, the same session, lock and label file), reads the bag in the background
and returns an :class:`AnnotateNotebook`, which a notebook shows as the page in an iframe
(the notebook's browser must run on the machine of the kernel, as with any 127.0.0.1 page).
``close()`` stops it; every change was saved when it was made.
"""

from __future__ import annotations

import html
import threading
from pathlib import Path

from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings, open_annotate
from contact_viewer.errors import ContactViewerError


class AnnotateNotebook:
    """A served annotate page, shown as an iframe by a notebook.

    Attributes:
        run: the page's run (``run.page``: its state, ``run.live``: the tune session).
        height: the iframe's height, CSS pixels.
        error: why reading the bag failed (also on the page), or None.
    """

    def __init__(self, run: AnnotateRun, height: int = 820) -> None:
        self.run = run
        self.height = height
        self.error: str | None = None
        self._loaded = threading.Thread(target=self._load, daemon=True, name="annotate-load")
        self._loaded.start()

    def _load(self) -> None:
        try:
            self.run.load()
        except ContactViewerError as err:
            self.error = str(err)

    @property
    def url(self) -> str:
        """The page's address (with its token)."""
        return self.run.url

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until the bag is read; True when it was (False: failed or still reading)."""
        self._loaded.join(timeout_s)
        return not self._loaded.is_alive() and self.error is None

    def close(self) -> None:
        """Stop the page and release the label file (every change is saved already)."""
        self._loaded.join(timeout=60.0)
        self.run.close()

    def _repr_html_(self) -> str:
        src = html.escape(self.url, quote=True)
        return (f'<iframe src="{src}" width="100%" height="{int(self.height)}" '
                'style="border:0" allow="fullscreen"></iframe>'
                f'<div><a href="{src}" target="_blank">open the annotate page in a tab</a></div>')

    def __repr__(self) -> str:
        return f"AnnotateNotebook({self.url})"


def annotate(bag: str | Path, *, labels_dir: str | Path | None = None,
             settings: AnnotateSettings | None = None, height: int = 820) -> AnnotateNotebook:
    """Serve the annotate page for ``bag``; the result shows it when it ends a cell.

    Args:
        bag: the bag.
        labels_dir: folder of label files (None: beside the bag).
        settings: everything else (``commands.annotate.AnnotateSettings``); its
            ``bags.labels_dir`` gives way to ``labels_dir`` when that is given.
        height: the iframe's height, CSS pixels.

    Raises:
        BagError, LabelFileError, ConfigError, ViewerError: as ``open_annotate``.
    """
    import dataclasses

    settings = settings or AnnotateSettings()
    if labels_dir is not None:
        settings = dataclasses.replace(settings, bags=dataclasses.replace(
            settings.bags, labels_dir=Path(labels_dir)))
    return AnnotateNotebook(open_annotate(Path(bag), settings), height=height)

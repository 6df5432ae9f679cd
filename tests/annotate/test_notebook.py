"""``contact_viewer.notebook.annotate``: the same page for Jupyter, shown as an iframe."""

from __future__ import annotations

import json
import re
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from contact_viewer.notebook import annotate
from contact_viewer.synthetic import BagTruth


def test_the_notebook_shows_the_served_page(leaf_bag: BagTruth, tmp_path: Path) -> None:
    shown = annotate(leaf_bag.path, labels_dir=tmp_path / "labels")
    try:
        assert shown.wait(120), shown.error
        frame = shown._repr_html_()
        src = re.search(r'<iframe src="([^"]+)"', frame)
        assert src is not None
        url = src.group(1).replace("&amp;", "&")
        assert url == shown.url and url.startswith("http://127.0.0.1:") and "token=" in url
        with urllib.request.urlopen(url, timeout=30) as r:
            assert b'id="viewer"' in r.read()
        token = url.split("token=")[1].split("&")[0]
        base = url.split("/?")[0]
        with urllib.request.urlopen(f"{base}/{token}/api/state?page=nb", timeout=30) as r:
            state = json.loads(r.read())
        assert state["phase"] == "ready" and state["read_only"] is None
        assert len([s for s in state["intervals"] if s["contact"]]) == len(leaf_bag.contacts_s)
        assert (tmp_path / "labels" / "synthetic_leaf1.contact.json").is_file()
    finally:
        shown.close()
    with pytest.raises(urllib.error.URLError):
        urllib.request.urlopen(url, timeout=5)
    assert not (tmp_path / "labels" / "synthetic_leaf1.contact.json.lock").exists()

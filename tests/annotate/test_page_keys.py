"""The annotate page's keys come from the server (``annotate.controller.page_keys``, built
from ``session.tune_input``'s table, which the terminal binds too: ``tests/cli/test_tune_ui.py``):
served in the page's configuration, each served action run by the server as the key's tune
command runs it, no copy of the table in the page's scripts, and the page's own keys (the
strip's, the bag bar's) none of the shared ones. A real browser presses one of the served
keys in ``test_browser.py`` (u: undo)."""

from __future__ import annotations

import json
import re
import urllib.request
from typing import Any

import pytest

from contact_viewer.annotate.assets import PAGE_DIR
from contact_viewer.annotate.controller import page_keys
from contact_viewer.commands.annotate import AnnotateRun
from contact_viewer.session.tune_input import NUDGE_KEYS, TUNE_KEYS
from contact_viewer.session.tuning import EDITS, STEPS


def _served_config(run: AnnotateRun) -> dict[str, Any]:
    with urllib.request.urlopen(run.url, timeout=30) as r:
        html = r.read().decode()
    found = re.search(r'<script id="config" type="application/json">(.*?)</script>', html, re.S)
    assert found, html[:500]
    config: dict[str, Any] = json.loads(found.group(1))
    return config


def _act(run: AnnotateRun, action: dict[str, Any]) -> tuple[int, dict[str, Any]]:
    url = f"http://127.0.0.1:{run.server.port}/{run.server.token}/api/action?page=p1"
    request = urllib.request.Request(url, data=json.dumps(action).encode(),
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=30) as r:
        return r.status, json.loads(r.read())


def test_the_page_is_served_the_table_and_each_key_acts(served: AnnotateRun) -> None:
    keys = _served_config(served)["keys"]
    assert keys == page_keys()
    assert set(keys["actions"]) == set(TUNE_KEYS) and keys["nudges"] == NUDGE_KEYS
    session = served.live.session if served.live else None
    assert session is not None
    for key, command in TUNE_KEYS.items():
        action = dict(keys["actions"][key])
        op, *args = command.split()
        if action["op"] == "edit":  # the page adds where (and the class from its menu)
            assert action == {"op": "edit", "name": op} and op in EDITS
            action |= {"t": 4.0, "label": "twig"} if op == "relabel" else {"t": 4.0}
        before = session.params.to_dict()
        status, answer = _act(served, action)
        assert status == 200, (key, answer)  # an action the server runs (it may refuse it)
        if op == "step":  # one step of the parameter the command names, its way
            name, direction = args[0], int(args[1])
            moved = session.params.to_dict()[name] - before[name]
            assert answer["ok"] and moved == pytest.approx(direction * STEPS[name]), (key, answer)
        elif op in ("undo", "redo", "save"):
            assert action == {"op": op}


def test_the_page_holds_no_copy_of_the_table() -> None:
    """page.js reads the keys from its configuration: no parameter, edit or nudge key of
    the table written in it (it learns the parameters from the state too)."""
    script = (PAGE_DIR / "page.js").read_text(encoding="utf-8")
    assert "CONFIG.keys" in script
    for name in STEPS:
        assert name not in script
    for edit in ("split", "delete", "merge", "flip"):
        assert f'"{edit}"' not in script
    for key in NUDGE_KEYS:  # no key -> seconds entry
        assert not re.search(rf'"{re.escape(key)}"\s*:', script), key


def test_the_pages_own_keys_are_none_of_the_shared_ones() -> None:
    """The strip (handled first) and the bag bar bind keys of their own; none may take one
    of the table's."""
    own: set[str] = set()
    for name in ("strip.js", "bag_bar.js"):
        script = (PAGE_DIR / name).read_text(encoding="utf-8")
        own |= set(re.findall(r'e\.key === "([^"]+)"', script))
    assert {"+", "-", "0", "Home", "ArrowLeft", "Escape", "n", "p"} <= own  # the scan sees them
    assert own & (set(TUNE_KEYS) | set(NUDGE_KEYS)) == set()


def test_the_pages_key_labels_are_the_tables() -> None:
    """The buttons' ``<kbd>`` labels and the footer's key list are written in index.html:
    each button shows the key the table binds to its command, and the footer names every key
    of the table (``ctrl+r`` as Ctrl-R on the redo button)."""
    html = (PAGE_DIR / "index.html").read_text(encoding="utf-8")
    key_of = {command: key for key, command in TUNE_KEYS.items() if len(key) == 1}
    buttons = re.findall(r'<button (?:data-edit="(\w+)"|id="(\w+)")[^>]*>[^<]*<kbd>(.)</kbd>',
                         html)
    assert len(buttons) >= 10, buttons
    for edit, button_id, shown in buttons:
        assert key_of[edit or button_id] == shown, (edit or button_id, shown)
    footer = re.search(r"<footer[^>]*>(.*?)</footer>", html, re.S)
    assert footer
    words = set(footer.group(1).replace("&lt;", "<").replace("&gt;", ">")
                .replace("/", " ").replace(",", " , ").split())
    missing = [k for k in [*TUNE_KEYS, *NUDGE_KEYS] if k != "ctrl+r" and k not in words]
    assert not missing, f"keys bound but not in the page's footer: {missing}"

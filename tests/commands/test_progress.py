"""The one progress reporter: a bar on a terminal, plain lines off one, notes and messages on
their streams."""

from __future__ import annotations

import io
from pathlib import Path

from contact_viewer.commands.progress import Progress
from contact_viewer.errors import LabelFileError


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_off_a_terminal_one_plain_line_per_bag_and_messages_on_stderr() -> None:
    err, out = io.StringIO(), io.StringIO()
    progress = Progress(stream=err, notes=out, lines=True)
    progress.begin(2, "segment")
    progress.warn("a.bag: quiet")
    progress.advance("data/a.bag", "new")
    failure = progress.fail(Path("data/b.bag"), LabelFileError("corrupt"))
    progress.note("table")
    assert err.getvalue().splitlines() == [
        "contact-viewer: warning: a.bag: quiet", "segment [1/2] data/a.bag: new",
        "contact-viewer: error: data/b.bag: corrupt", "segment [2/2] data/b.bag: error"]
    assert out.getvalue() == "table\n" and "\r" not in err.getvalue()
    assert (failure.path, failure.exit_code) == (Path("data/b.bag"), 3)
    assert progress.messages == ["warning: a.bag: quiet", "error: data/b.bag: corrupt"]


def test_on_a_terminal_a_bar_cleared_before_every_message() -> None:
    err = Terminal()
    progress = Progress(stream=err, notes=err, lines=True)
    progress.begin(3, "evaluating")
    progress.start("a.bag")
    progress.advance()
    progress.note("a.bag: 10 windows")
    progress.close()
    text = err.getvalue()
    assert "evaluating [" in text and "1/3 a.bag" in text
    assert "[1/3]" not in text, "no plain lines on a terminal"
    assert "\r\x1b[Ka.bag: 10 windows\n" in text, "the bar is cleared before a note"
    assert text.endswith("\r\x1b[K"), "closing clears the bar"


def test_a_single_bag_draws_no_bar_and_the_default_prints_nothing() -> None:
    err = Terminal()
    single = Progress(stream=err, lines=True)
    single.begin(1, "segment")
    single.advance("a.bag", "new")
    assert err.getvalue() == ""
    quiet = Progress()
    quiet.begin(2, "segment")
    quiet.warn("kept")
    quiet.advance("a.bag", "new")
    assert quiet.messages == ["warning: kept"]


def test_debug_prints_the_traceback_being_handled_or_a_workers() -> None:
    err = io.StringIO()
    progress = Progress(stream=err, debug=True)
    try:
        raise LabelFileError("corrupt", path="x.json")
    except LabelFileError as caught:
        progress.fail(Path("x.bag"), caught)
    assert "Traceback" in err.getvalue() and "LabelFileError" in err.getvalue()
    progress.error("worker failed", details="Traceback (most recent call last):\n  boom\n")
    assert err.getvalue().endswith("  boom\ncontact-viewer: error: worker failed\n")

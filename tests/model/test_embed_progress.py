"""Progress within one bag's embedding: ``embed``, ``train``'s frozen stage, ``evaluate``'s
and ``view --model``'s model pass report the windows done of the bag's total, a batch at a time, on
stderr (off a terminal: a bag's first batch, its last, and a line at most every 10 s)."""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.cli import main
from contact_viewer.commands.progress import Progress
from contact_viewer.synthetic import BagTruth

LINE = re.compile(r"^embedding (\S+): windows (\d+)/(\d+)$", re.MULTILINE)


def planted_windows(truth: BagTruth, window_s: float = 0.8, stride_s: float = 0.4) -> int:
    """Windows of the bag's decoded audio (planted sample count), none past its end."""
    duration = truth.n_audio_samples / truth.sample_rate
    return math.floor((duration - window_s) / stride_s + 1e-9) + 1


def counts(err: str, name: str) -> list[tuple[int, int]]:
    return [(int(d), int(t)) for n, d, t in LINE.findall(err) if n == name]


def assert_batches(seen: list[tuple[int, int]], total: int, batch: int) -> None:
    """The bag's lines: its first batch, then more windows each time, ending at the total."""
    assert seen, "no window progress"
    assert {t for _, t in seen} == {total}
    done = [d for d, _ in seen]
    assert done[0] == min(batch, total) and done[-1] == total
    assert done == sorted(set(done))
    assert all(d % batch == 0 for d in done[:-1])


def test_windows_progress_in_embed_train_and_evaluate(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_encoders: Any,
        make_bag: Callable[..., BagTruth], capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    bags = [make_bag(name="probe_twig1.bag", label="twig", duration_s=6.0,
                     contacts=((1.5, 3.5),), seed=31),
            make_bag(name="probe_leaf2.bag", label="leaf", duration_s=4.0,
                     contacts=((1.0, 2.6),), seed=32)]
    paths = [str(b.path) for b in bags]
    enc = [*tiny_encoders.fusion_args(tmp_path), "--device", "cpu"]
    totals = {b.path.name: planted_windows(b) for b in bags}
    assert totals == {"probe_twig1.bag": 13, "probe_leaf2.bag": 8}

    # train first (the cache is empty): its frozen stage embeds the labelled windows.
    # "inside": windows across a contact's edge get no class, so fewer than all.
    out = tmp_path / "model"
    assert main(["train", *paths, "--kind", "fusion", "--out", str(out), *enc, "--epochs", "1",
                 "--val", "0", "--batch-size", "4", "--window-rule", "inside",
                 "--allow-missing-class"]) == 0
    err = capsys.readouterr().err
    for b in bags:
        seen = counts(err, b.path.name)
        assert_batches(seen, seen[-1][1], 4)
        # The windows across the planted contact's edges are left out.
        assert 0 < seen[-1][1] < totals[b.path.name]

    # embed then stores every window: each bag's windows, batches of 3.
    assert main(["embed", *paths, *enc, "--batch-size", "3", "--window-rule", "inside"]) == 0
    err = capsys.readouterr().err
    for name, total in totals.items():
        assert_batches(counts(err, name), total, 3)

    # evaluate on fresh cache: its model pass embeds every window, batches of 5.
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache2"))
    assert main(["evaluate", *paths, "--model", str(out), "--no-viewer", "--device", "cpu",
                 "--batch-size", "5"]) == 0
    err = capsys.readouterr().err
    for name, total in totals.items():
        assert_batches(counts(err, name), total, 5)
    # From the cache: no encoder runs, no window lines.
    assert main(["evaluate", *paths, "--model", str(out), "--no-viewer", "--device", "cpu"]) == 0
    assert not LINE.findall(capsys.readouterr().err)

    # view --model on a fresh cache: its model pass embeds every window too, batches of 6.
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache3"))
    assert main(["view", *paths, "--model", str(out), "--save", str(tmp_path / "v.rrd"),
                 "--device", "cpu", "--batch-size", "6"]) == 0
    err = capsys.readouterr().err
    for name, total in totals.items():
        assert_batches(counts(err, name), total, 6)


class Terminal(io.StringIO):
    """A stream that says it is a terminal (the bar is drawn on it)."""

    def isatty(self) -> bool:
        return True


def test_on_a_terminal_the_window_count_is_on_the_bar_and_throttled() -> None:
    stream = Terminal()
    progress = Progress(stream=stream)
    progress.begin(1, "embedding")  # one bag: no bar of bags, but the windows are shown
    progress.start("a.bag")
    progress.window_draw_s = 3600.0  # nothing but the first and last batch is due
    for done in (4, 8, 12, 16, 18):
        progress.windows(done, 18)
    drawn = [part for part in stream.getvalue().split("\r\x1b[K") if part]
    assert drawn == ["embedding [..............................] 0/1 a.bag windows 4/18",
                     "embedding [..............................] 0/1 a.bag windows 18/18"]
    progress.window_draw_s = 0.0  # every batch due
    progress.windows(5, 9, "b.bag")
    assert stream.getvalue().endswith("0/1 b.bag windows 5/9")
    # Off a terminal nothing is drawn; without a stream nothing at all.
    quiet = Progress()
    quiet.windows(1, 2, "c.bag")
    assert quiet.messages == []

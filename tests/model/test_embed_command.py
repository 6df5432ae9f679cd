"""``contact-viewer embed``: real bags, tiny random encoders, the real cache folder.

After ``embed``, ``train`` and ``evaluate`` on the same bags must find every embedding they
need: they add no embeddings entry to the cache (they would, had they run the encoders).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from model_pass import prepare_bag
from safetensors import safe_open

from contact_viewer.cli import main
from contact_viewer.synthetic import BagTruth


def entries(cache: Path, kind: str) -> set[Path]:
    return set((cache / kind).rglob("*.safetensors")) if (cache / kind).is_dir() else set()


def rows(path: Path) -> dict[str, int]:
    with safe_open(str(path), framework="numpy") as f:
        return {k: int(f.get_slice(k).get_shape()[0]) for k in f.keys()}  # noqa: SIM118


@pytest.fixture
def setup(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_encoders: Any,
          make_bag: Callable[..., BagTruth]) -> tuple[list[BagTruth], list[str], Path]:
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    bags = [make_bag(name="probe_twig1.bag", label="twig", duration_s=5.0,
                     contacts=((1.4, 3.2),), seed=11),
            make_bag(name="probe_leaf2.bag", label="leaf", duration_s=5.0,
                     contacts=((2.0, 3.8),), seed=12)]
    enc = tiny_encoders.fusion_args(tmp_path, vit=True)
    return bags, enc, tmp_path / "cache"


def test_embed_fills_what_train_and_evaluate_read(
        setup: tuple[list[BagTruth], list[str], Path], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    bags, enc, cache = setup
    paths = [str(b.path) for b in bags]
    # inside: windows across a contact's edge get no class, so train fits on fewer windows
    # than evaluate predicts: two entries per bag.
    rule = ["--window-rule", "inside"]
    assert main(["embed", *paths, *enc, *rule, "--device", "cpu", "--batch-size", "3"]) == 0
    assert "2 bags embedded, 0 already cached, 0 failed" in capsys.readouterr().out
    stored = entries(cache, "embeddings")
    # Per bag: every window (evaluate / view) and the labelled ones (train); one entry when
    # the window rule labels them all (ambient is a class too).
    planned = [prepare_bag(b.path, window_s=0.8, stride_s=0.4,
                           window_rule="inside").windows for b in bags]
    expected = []
    for wins in planned:
        n_labelled = sum(w.truth is not None for w in wins)
        expected += [len(wins)] if n_labelled == len(wins) else [len(wins), n_labelled]
    got = sorted(next(iter(rows(p).values())) for p in stored)
    assert got == sorted(expected) and len(stored) == 4
    assert all(set(rows(p)) == {"ast", "clap", "vit"} for p in stored)

    out = tmp_path / "model"
    assert main(["train", *paths, "--kind", "fusion", "--out", str(out), *enc, *rule,
                 "--epochs", "2", "--val", "0", "--device", "cpu", "--batch-size", "2",
                 "--allow-missing-class"]) == 0
    assert entries(cache, "embeddings") == stored  # train ran no encoder
    assert main(["evaluate", *paths, "--model", str(out), "--no-viewer", "--device", "cpu",
                 "--out", str(tmp_path / "report")]) == 0
    assert entries(cache, "embeddings") == stored  # nor did evaluate
    assert len(entries(cache, "predictions")) == 2
    capsys.readouterr()
    import torch

    if not torch.cuda.is_available():  # a GPU asked for and none there: one line, exit 2
        for argv in (["train", paths[0], "--kind", "fusion", "--out", str(tmp_path / "m2"),
                      *enc, "--allow-missing-class"],
                     ["evaluate", paths[0], "--model", str(out), "--no-viewer"],
                     [paths[0], "--model", str(out), "--save", str(tmp_path / "v.rrd")]):
            assert main([*argv, "--device", "cuda"]) == 2
            err = capsys.readouterr().err
            assert "--device cuda: torch sees no GPU" in err and "Traceback" not in err
    # Again, from the model directory: its encoders and windows, everything already there.
    assert main(["embed", *paths, "--model", str(out), *rule, "--device", "cpu"]) == 0
    assert "0 bags embedded, 2 already cached" in capsys.readouterr().out


def test_embed_refusals_are_one_line(setup: tuple[list[BagTruth], list[str], Path],
                                     tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import torch

    bags, enc, cache = setup
    bag = str(bags[0].path)
    assert main(["embed", bag]) == 4
    err = capsys.readouterr().err
    assert "embed needs encoders: --model DIR" in err and "Traceback" not in err
    assert main(["embed", bag, *enc, "--batch-size", "0"]) == 2
    assert "batch size 0 must be a whole number >= 1" in capsys.readouterr().err
    if not torch.cuda.is_available():
        assert main(["embed", bag, *enc, "--device", "cuda"]) == 2
        err = capsys.readouterr().err
        assert "--device cuda: torch sees no GPU" in err and "Traceback" not in err
    assert main(["embed", str(tmp_path / "missing.bag"), *enc, "--device", "cpu"]) != 0
    assert "missing.bag" in capsys.readouterr().err
    assert not entries(cache, "embeddings")


def test_embed_fills_the_cache_for_sounddevice_ros_bags(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_encoders: Any,
        make_bag: Callable[..., BagTruth], capsys: pytest.CaptureFixture[str]) -> None:
    """The paper's lab's recorder (44.1 kHz stereo float32 blocks, an AudioInfo each), ROS 1
    and ROS 2 (mcap), no reading option: one entry per bag of every window, each encoder's."""
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    bags = [make_bag(recorder="sounddevice_ros", name="probe_twig1.bag", label="twig",
                     duration_s=5.0, contacts=((1.4, 3.2),), seed=11),
            make_bag(recorder="sounddevice_ros", ros_version=2, name="probe_leaf2",
                     label="leaf", duration_s=5.0, contacts=((2.0, 3.8),), seed=12)]
    paths = [str(b.path) for b in bags]
    enc = tiny_encoders.fusion_args(tmp_path, vit=True)
    assert main(["embed", *paths, *enc, "--device", "cpu"]) == 0
    assert "2 bags embedded, 0 already cached, 0 failed" in capsys.readouterr().out
    stored = entries(tmp_path / "cache", "embeddings")
    planned = [len(prepare_bag(b.path, window_s=0.8, stride_s=0.4).windows) for b in bags]
    assert sorted(next(iter(rows(p).values())) for p in stored) == sorted(planned)
    assert all(set(rows(p)) == {"ast", "clap", "vit"} for p in stored)
    assert main(["embed", *paths, *enc, "--device", "cpu"]) == 0
    assert "0 bags embedded, 2 already cached" in capsys.readouterr().out

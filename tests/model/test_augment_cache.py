"""Augmented windows of the fusion kind are embedded once and cached like the others:
``embed --augment`` fills what ``train --augment`` reads, a second ``train`` with the same
augmentation runs no encoder and writes the same ``training.json``, and the key changes with
the seed and with the noise WAV's content (counted by ``model.encoders.ENCODER_CALLS``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import soundfile as sf
from model_pass import prepare_bag

from contact_viewer.cli import main
from contact_viewer.model.encoders import ENCODER_CALLS
from contact_viewer.synthetic import BagTruth
from contact_viewer.synthetic.demo import write_noise_references

COPIES = 2


def test_augmented_copies_are_embedded_once(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tiny_encoders: Any,
        make_bag: Callable[..., BagTruth], capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    bags = [make_bag(name="probe_twig1.bag", label="twig", duration_s=4.0,
                     contacts=((1.2, 2.8),), seed=41),
            make_bag(name="probe_leaf2.bag", label="leaf", duration_s=4.0,
                     contacts=((1.6, 3.0),), seed=42)]
    paths = [str(b.path) for b in bags]
    write_noise_references(tmp_path, seed=3, duration_s=2.0)
    noise = tmp_path / "robo_humming.wav"
    enc = [*tiny_encoders.fusion_args(tmp_path), "--device", "cpu"]
    aug = ["--augment-noise", str(noise), "--augment-copies", str(COPIES)]
    planned = [prepare_bag(b.path, window_s=0.8, stride_s=0.4).windows for b in bags]
    windows = sum(len(w) for w in planned)
    labelled = sum(1 for wins in planned for w in wins if w.truth is not None)

    def encoded(argv: list[str]) -> int:
        """Windows the encoders ran during one command (which must succeed)."""
        before = ENCODER_CALLS.windows
        assert main(argv) == 0, capsys.readouterr().err
        return ENCODER_CALLS.windows - before

    # embed --augment: every window of each bag, plus its copies' (its labelled windows each).
    assert encoded(["embed", *paths, *enc, *aug, "--augment-seed", "5"]) == \
        windows + COPIES * labelled
    said = capsys.readouterr().out
    for b, wins in zip(bags, planned, strict=True):
        n = sum(w.truth is not None for w in wins)
        assert f"{b.path}: {len(wins)} windows ({n} labelled, {COPIES * n} augmented), " \
               "embedded" in said
    out = tmp_path / "model"
    train = ["train", *paths, "--kind", "fusion", "--allow-missing-class", "--out", str(out),
             *enc, *aug, "--augment-seed", "5", "--val", "0", "--epochs", "2"]
    assert encoded(train) == 0  # train read every embedding: originals and copies
    first = capsys.readouterr().out
    assert f"fusion embeddings: 0 windows computed, {labelled * (1 + COPIES)} read" in first
    record = (out / "training.json").read_text()
    assert json.loads(record)["augment"]["train_copies"] == COPIES * len(bags)

    assert encoded(train) == 0  # again: nothing to compute, the same record
    assert (out / "training.json").read_text() == record

    # Another seed: new copies (their windows only); the originals come from the cache.
    assert encoded([*train[:-4], "--augment-seed", "6", "--val", "0", "--epochs", "2"]) == \
        COPIES * labelled
    # The same WAV path with other content (another recording): new copies again.
    other, rate = sf.read(noise, dtype="float32")
    sf.write(noise, other[::-1].copy(), rate, subtype="PCM_16")
    assert encoded(train) == COPIES * labelled

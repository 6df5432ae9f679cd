"""Without the `model` extra, the model commands fail with one line naming the extra and
what is missing, before any bag is read or any file written; every other command works.

Each command runs as a user runs it, in a child process (``python -m contact_viewer.cli``)
where the extra's libraries cannot be imported: a ``sitecustomize`` on its ``PYTHONPATH``
puts None in ``sys.modules`` for them, so ``import torch`` raises ModuleNotFoundError and
``importlib.util.find_spec("torch")`` is None, as on an install without the extra.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from child_env import headless_env
from constant_model import constant_features_model

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.errors import ModelError
from contact_viewer.labels.store import load_labels
from contact_viewer.model import ModelConfig
from contact_viewer.synthetic import BagTruth

#: The extra's libraries (pyproject.toml's ``model`` extra).
EXTRA = ("torch", "torchvision", "transformers", "timm")
#: How every model command's message ends.
INSTALL = ("which is not installed: install the model extra, pip install -e '.[model]' "
           "(or pip install 'contact-viewer[model]')")
TRAINING = f"training needs torch, {INSTALL}"
FUSION = f"the fusion model needs torch, transformers, timm, {INSTALL}"


def _without(folder: Path, names: tuple[str, ...] = EXTRA) -> dict[str, str]:
    """The environment of a command on an install without ``names``; a private labels
    folder and model cache under ``folder``."""
    hider = folder / "without_extra"
    hider.mkdir()
    (hider / "sitecustomize.py").write_text(
        f"import sys\nsys.modules.update(dict.fromkeys({names!r}))\n", encoding="utf-8")
    env: dict[str, str] = headless_env(folder / "xdg")
    env["PYTHONPATH"] = os.pathsep.join([str(hider), *filter(None, [env.get("PYTHONPATH")])])
    env["CONTACT_VIEWER_CACHE"] = str(folder / "cache")
    return env


def _run(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    # Not in the checkout: ``python -m`` would import the package from there.
    return subprocess.run([sys.executable, "-m", "contact_viewer.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=180)


def _fusion_model(folder: Path) -> Path:
    """A fusion model folder as training leaves one (config.json with the head's input
    sizes, model.safetensors with a FusionHead's weights), made here where torch is."""
    from safetensors.numpy import save_file

    from contact_viewer.model.heads import FusionHead, token_groups

    cfg = ModelConfig(kind="fusion")
    f = replace(cfg.fusion, d_model=16, n_heads=2, ff_dim=32, n_layers=1,
                input_dims={"ast": 32, "clap": 16})
    # The encoders' folders are not needed: the extra is asked for before they are looked at.
    cfg = replace(cfg, fusion=f, encoders=replace(cfg.encoders, ast=str(folder / "ast"),
                                                  clap=str(folder / "clap")))
    head = FusionHead(f.input_dims, token_groups(["ast", "clap"], f.tokens), len(cfg.classes),
                      d_model=f.d_model, n_layers=f.n_layers, n_heads=f.n_heads,
                      ff_dim=f.ff_dim, dropout=f.dropout)
    cfg.save(folder)
    save_file({k: v.detach().numpy() for k, v in head.state_dict().items()},
              str(folder / "model.safetensors"))
    return folder


def test_the_extra_cannot_be_imported_there(tmp_path: Path) -> None:
    """What the other tests stand on: in that environment the extra is missing."""
    code = ("import importlib.util, sys; print([importlib.util.find_spec(m) for m in "
            "sys.argv[1:]]); import contact_viewer.model.heads")
    proc = subprocess.run([sys.executable, "-c", code, *EXTRA], env=_without(tmp_path),
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.stdout == "[None, None, None, None]\n", proc.stderr
    assert proc.returncode == 1 and "ModuleNotFoundError: import of torch halted" in proc.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["train", "{missing}", "--kind", "features", "--out", "{out}"], TRAINING),
    (["train", "{missing}", "--kind", "fusion", "--out", "{out}"], FUSION),
    (["demo", "--model-demo", "--out", "{out}", "--no-viewer"], TRAINING),
    (["embed", "{missing}", "--model", "{fusion}"], FUSION),
    (["evaluate", "{bag}", "--model", "{fusion}", "--out", "{out}", "--no-viewer"], FUSION),
], ids=["train_features", "train_fusion", "model_demo", "embed", "evaluate_fusion"])
def test_a_model_command_is_one_line_naming_the_extra(
        args: list[str], message: str, ros1_bag: BagTruth, tmp_path: Path) -> None:
    """ModelError's exit status, that one line, no traceback; the bag is not read (a missing one
    is not named), no output folder, no cache, no label file."""
    fusion = _fusion_model(tmp_path / "fusion_model") if "{fusion}" in args else None
    values = {"{missing}": str(tmp_path / "not_there_leaf1.bag"), "{out}": str(tmp_path / "out"),
              "{bag}": str(ros1_bag.path), "{fusion}": str(fusion)}
    proc = _run([values.get(a, a) for a in args], _without(tmp_path), tmp_path)
    assert proc.returncode == ModelError.exit_code, (proc.stdout, proc.stderr)
    assert proc.stderr.splitlines() == [f"contact-viewer: error: {message}"], proc.stderr
    assert "Traceback" not in proc.stdout
    assert not (tmp_path / "out").exists() and not (tmp_path / "cache").exists()
    assert not (tmp_path / "xdg").exists()


def test_the_message_names_exactly_the_missing_library(tmp_path: Path) -> None:
    proc = _run(["train", str(tmp_path / "not_there_leaf1.bag"), "--kind", "fusion", "--out",
                 str(tmp_path / "out")], _without(tmp_path, ("timm",)), tmp_path)
    assert proc.returncode == ModelError.exit_code
    assert proc.stderr.splitlines() == [f"contact-viewer: error: the fusion model needs timm, "
                                        f"{INSTALL}"], proc.stderr


def test_the_other_commands_work_without_it(ros1_bag: BagTruth, tmp_path: Path) -> None:
    """info, segment, view --save, train --help, and evaluate with a trained features model
    (its forward pass is numpy)."""
    env = _without(tmp_path)
    bag = str(ros1_bag.path)
    info = _run(["info", bag], env, tmp_path)
    assert info.returncode == 0 and bag in info.stdout, info.stderr
    labels = tmp_path / "labels"
    segment = _run(["segment", bag, "--labels-dir", str(labels)], env, tmp_path)
    assert segment.returncode == 0, segment.stderr
    assert load_labels(labels / f"{ros1_bag.path.stem}.contact.json",
                       expected_fingerprint=fingerprint(ros1_bag.path).to_dict())
    view = _run(["view", bag, "--save", str(tmp_path / "view.rrd")], env, tmp_path)
    assert view.returncode == 0 and (tmp_path / "view.rrd").stat().st_size > 0, view.stderr
    helped = _run(["train", "--help"], env, tmp_path)
    assert helped.returncode == 0 and "--kind" in helped.stdout, helped.stderr
    model = constant_features_model(tmp_path / "always_leaf", "leaf")
    out = tmp_path / "evaluation"
    evaluate = _run(["evaluate", bag, "--model", str(model), "--labels-dir", str(labels),
                     "--out", str(out), "--no-viewer"], env, tmp_path)
    assert evaluate.returncode == 0, evaluate.stderr
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["model"]["kind"] == "features", report.keys()
    for proc in (info, segment, view, helped, evaluate):
        assert "Traceback" not in proc.stdout + proc.stderr

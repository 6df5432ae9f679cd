"""Without the `model` extra, training and fusion fail with one message naming the extra.

PyTorch is installed wherever these tests run, so its absence is simulated by making
``importlib.util.find_spec`` report it missing: the one thing ``require_model_extra`` asks.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.cli import main
from contact_viewer.errors import ModelError
from contact_viewer.model.base import require_model_extra


@pytest.fixture
def no_torch(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec

    def find_spec(name: str, *args: Any, **kwargs: Any) -> Any:
        return None if name.split(".")[0] == "torch" else real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)


def test_require_model_extra_names_the_extra(no_torch: None) -> None:
    with pytest.raises(ModelError, match=r"install the model extra, pip install -e '\.\[model\]'"):
        require_model_extra("training")
    with pytest.raises(ModelError, match="the fusion model needs torch"):
        require_model_extra("the fusion model")


def test_the_message_names_exactly_the_missing_library(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec

    def find_spec(name: str, *args: Any, **kwargs: Any) -> Any:
        return None if name.split(".")[0] == "timm" else real(name, *args, **kwargs)

    require_model_extra("training")  # everything installed here: no error
    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    with pytest.raises(ModelError) as caught:
        require_model_extra("the fusion model")
    assert "needs timm," in str(caught.value) and "torch" not in str(caught.value).split("needs")[1]


def test_train_without_torch_fails_before_reading_any_bag(
        no_torch: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing_bag = tmp_path / "not_there_leaf1.bag"
    status = main(["train", str(missing_bag), "--kind", "features", "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err
    assert status == ModelError.exit_code
    assert "model extra" in err and "not_there" not in err and "Traceback" not in err
    assert not (tmp_path / "m").exists()


def test_model_demo_without_torch_writes_no_bag(
        no_torch: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["demo", "--model-demo", "--out", str(tmp_path / "demo"), "--no-viewer"])
    assert status == ModelError.exit_code
    assert "model extra" in capsys.readouterr().err
    assert not (tmp_path / "demo").exists()

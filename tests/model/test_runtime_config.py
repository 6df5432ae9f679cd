"""``[model]`` in the TOML config: the encoders' device, batch size and precision for
``train``, ``evaluate``, ``view --model`` and ``embed``; the command line wins; a bad value
is a ConfigError naming the file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.cli import build_parser, common, main
from contact_viewer.config import MODEL_DEVICES, load_config
from contact_viewer.errors import ConfigError
from contact_viewer.model.device import DEFAULT_BATCH, DEVICES, EncoderRuntime, unused_runtime
from contact_viewer.synthetic import BagTruth


def test_config_devices_are_the_runtime_devices() -> None:
    assert MODEL_DEVICES == DEVICES


def test_what_a_features_model_ignores_is_named() -> None:
    """Only what would have changed something: cuda, half, another batch size; never for a
    fusion model, whose encoders use them."""
    for quiet in (EncoderRuntime(), EncoderRuntime(device="cpu"),
                  EncoderRuntime(batch_size=DEFAULT_BATCH, threads=2)):
        assert unused_runtime("features", quiet) is None
    loud = EncoderRuntime(device="cuda", half=True, batch_size=DEFAULT_BATCH + 1)
    assert unused_runtime("fusion", loud) is None
    assert unused_runtime("features", EncoderRuntime(half=True)).startswith(  # type: ignore[union-attr]
        "half precision has no effect: a features model has no encoders")
    assert unused_runtime("features", loud).startswith(  # type: ignore[union-attr]
        f"device cuda, half precision and batch size {DEFAULT_BATCH + 1} have no effect")


def _config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "lab.toml"
    path.write_text(text)
    return path


def test_model_section_read_and_the_command_line_wins(tmp_path: Path) -> None:
    path = _config(tmp_path, '[model]\ndevice = "cpu"\nbatch_size = 3\nhalf = false\n')
    assert load_config(path).model == {"device": "cpu", "batch_size": 3, "half": False}
    parser = build_parser()

    def runtime(*extra: str) -> EncoderRuntime:
        return common.encoder_runtime(parser.parse_args(
            ["embed", "x.bag", "--ast", "a", "--config", str(path), *extra]))

    assert runtime() == EncoderRuntime(device="cpu", batch_size=3, half=False)
    assert runtime("--batch-size", "5", "--device", "auto") == \
        EncoderRuntime(device="auto", batch_size=5)
    assert runtime("--half").half is True
    half = _config(tmp_path, "[model]\nhalf = true\n")
    args = parser.parse_args(["train", "x.bag", "--kind", "fusion", "--out", "m",
                              "--config", str(half), "--no-half"])
    assert common.encoder_runtime(args) == EncoderRuntime()  # --no-half beats half = true
    # No [model], no options: the defaults.
    assert common.encoder_runtime(parser.parse_args(["embed", "x.bag", "--ast", "a"])) == \
        EncoderRuntime()


@pytest.mark.parametrize(("text", "problem"), [
    ('device = "gpu"', "[model] device = 'gpu' must be one of auto, cpu, cuda"),
    ("batch_size = 0", "[model] batch_size = 0 must be a whole number >= 1"),
    ("batch_size = 2.5", "[model] batch_size = 2.5 must be a whole number >= 1"),
    ("batch_size = true", "[model] batch_size = True must be a whole number >= 1"),
    ('half = "yes"', "[model] half = 'yes' must be true or false"),
    ("threads = 2", "unknown key(s) threads in [model]"),
])
def test_bad_model_values_are_config_errors_naming_the_file(tmp_path: Path, text: str,
                                                            problem: str) -> None:
    path = _config(tmp_path, f"[model]\n{text}\n")
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert problem in str(caught.value) and str(path) in str(caught.value)


def test_commands_read_model_section(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     tiny_encoders: Any, make_bag: Callable[..., BagTruth],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    """train, evaluate, view --model and embed take [model] from --config (a GPU asked for
    there and none present: the refusal, one line), the command line overrides it, and a
    bad value stops embed with one line naming the file."""
    import torch

    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    bag = str(make_bag(name="probe_twig1.bag", label="twig", duration_s=4.0,
                       contacts=((1.2, 2.8),), seed=21).path)
    enc = tiny_encoders.fusion_args(tmp_path)
    cpu = _config(tmp_path, '[model]\ndevice = "cpu"\nbatch_size = 2\n')
    out = tmp_path / "model"
    assert main(["train", bag, "--kind", "fusion", "--out", str(out), *enc, "--epochs", "1",
                 "--val", "0", "--config", str(cpu), "--allow-missing-class"]) == 0
    capsys.readouterr()
    bad = _config(tmp_path, "[model]\nbatch_size = -1\n")
    assert main(["embed", bag, *enc, "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}" in err and "batch_size = -1" in err and "Traceback" not in err
    if torch.cuda.is_available():
        return
    gpu = tmp_path / "gpu.toml"
    gpu.write_text('[model]\ndevice = "cuda"\n')
    for argv in (["train", bag, "--kind", "fusion", "--out", str(tmp_path / "m2"), *enc,
                  "--allow-missing-class"],
                 ["evaluate", bag, "--model", str(out), "--no-viewer"],
                 [bag, "--model", str(out), "--save", str(tmp_path / "v.rrd")],
                 ["embed", bag, "--model", str(out)]):
        assert main([*argv, "--config", str(gpu)]) == 2, argv
        err = capsys.readouterr().err
        assert "torch sees no GPU" in err and "Traceback" not in err
    # --device cpu on the command line beats the config's cuda.
    assert main(["embed", bag, "--model", str(out), "--config", str(gpu),
                 "--device", "cpu"]) == 0
    assert "1 bags embedded" in capsys.readouterr().out

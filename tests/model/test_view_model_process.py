"""view --model in the command's own process (main() reading sys.argv, so
cli.view.keep_pandas_out is active): a fusion model's encoders still load."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.synthetic import BagTruth


@pytest.fixture
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    from contact_viewer.synthetic import BagSpec, write_bag

    path = tmp_path_factory.mktemp("bagpass") / "probe_twig1.bag"
    return write_bag(path, BagSpec(label="twig", duration_s=6.0, contacts=((1.6, 3.4),),
                                   width=160, height=120, seed=5))


def test_view_with_a_fusion_model_in_the_command_process(
        tiny_encoders: Any, short_bag: BagTruth, tmp_path: Path,
        monkeypatch: Any) -> None:
    from contact_viewer.cli import main

    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "fusion"
    assert main(["train", str(short_bag.path), "--kind", "fusion", "--out", str(out),
                 *tiny_encoders.fusion_args(tmp_path, vit=True),
                 "--epochs", "1", "--val", "0", "--allow-missing-class"]) == 0
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["CONTACT_VIEWER_CACHE"] = str(tmp_path / "fresh-cache")  # encoders must load
    script = ("import sys; from contact_viewer.cli import main; "
              f"sys.argv = ['contact-viewer', {str(short_bag.path)!r}, '--model', {str(out)!r},"
              f" '--save', {str(tmp_path / 'v.rrd')!r}]; sys.exit(main())")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=300, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]

"""Fixtures of the command-function tests (bags: ``tests/support/command_bags.py``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from command_bags import probe_spec, robot_spec

from contact_viewer.synthetic import BagTruth, write_bag


@pytest.fixture
def isolated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Keep the user's default labels folder and model cache out of a test."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def probe_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("probe") / "probe_leaf1.bag", probe_spec())


@pytest.fixture(scope="module")
def robot_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("robot") / "robot_trunk1.bag", robot_spec())

"""Fixtures of the annotate tests: a planted bag, and ``contact-viewer annotate`` started as a
subprocess (``annotate_harness.Annotate``), killed at the end if still running."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from annotate_harness import Annotate
from child_env import headless_env

from contact_viewer.synthetic import BagSpec, BagTruth, write_bag


@pytest.fixture(scope="package")
def leaf_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A 15 s leaf bag, contacts planted at 3-5.5 s and 9-11.5 s (receive times at buffer
    ends, loud steady noise), with a camera and a force sensor."""
    folder = tmp_path_factory.mktemp("annotate_bag")
    return write_bag(folder / "synthetic_leaf1.bag", BagSpec(width=160, height=120, fps=10.0))


@pytest.fixture
def annotate_env(tmp_path: Path) -> dict[str, str]:
    """No display, a private default labels folder."""
    return headless_env(tmp_path / "xdg-data")


@pytest.fixture
def start_annotate(annotate_env: dict[str, str]) -> Iterator[Callable[..., Annotate]]:
    """Start ``annotate`` subprocesses; each is killed at the end if still running."""
    started: list[Annotate] = []

    def start(*args: str) -> Annotate:
        run = Annotate(list(args), annotate_env)
        started.append(run)
        return run

    yield start
    for run in started:
        if run.proc.poll() is None:
            run.proc.send_signal(signal.SIGKILL)
            run.proc.wait()

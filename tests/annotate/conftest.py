"""Fixtures of the annotate tests: a planted bag, that bag served in this process, and
``contact-viewer annotate`` started as a subprocess (``annotate_harness.Annotate``), killed at
the end if still running."""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from annotate_harness import Annotate
from child_env import headless_env

from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings, open_annotate
from contact_viewer.commands.settings import BagSettings
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag


@pytest.fixture(scope="package")
def leaf_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A 15 s leaf bag, contacts planted at 3-5.5 s and 9-11.5 s (receive times at buffer
    ends, loud steady noise), with a camera and a force sensor."""
    folder = tmp_path_factory.mktemp("annotate_bag")
    return write_bag(folder / "synthetic_leaf1.bag", BagSpec(width=160, height=120, fps=10.0))


@pytest.fixture
def served(leaf_bag: BagTruth, tmp_path: Path) -> Iterator[AnnotateRun]:
    """``leaf_bag`` opened in this process as ``annotate`` opens it, loaded, labels in a private
    folder (the dataset page's tests have their own ``served``)."""
    settings = AnnotateSettings(bags=BagSettings(labels_dir=tmp_path / "labels"), user="ana")
    with open_annotate(leaf_bag.path, settings) as run:
        run.load()
        yield run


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

"""Shared fixtures: small synthetic bags written once per test session.

Each fixture returns the :class:`~contact_viewer.synthetic.BagTruth` of a real bag on disk;
``truth.path`` is what a reader opens. Frames are 160x120 to keep writing well under a second.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

#: Frame size (width, height) in pixels used by the fixtures unless a test asks otherwise.
SMALL: dict[str, Any] = {"width": 160, "height": 120}


@pytest.fixture(scope="session")
def ros1_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """Default spec (ROS 1, leaf, 22050 Hz mono S16LE, rgb8, wrench), 160x120 frames."""
    path = tmp_path_factory.mktemp("ros1") / "synthetic_leaf1.bag"
    return write_bag(path, BagSpec(**SMALL))


@pytest.fixture(scope="session")
def mcap_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """ROS 2 mcap bag folder, twig, JPEG CompressedImage, 160x120 frames."""
    path = tmp_path_factory.mktemp("mcap") / "synthetic_twig1"
    return write_bag(path, BagSpec(label="twig", ros_version=2, image_encoding="jpeg", **SMALL))


@pytest.fixture(scope="session")
def stereo_f32_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """ROS 1 robot trunk bag: 44100 Hz stereo F32LE, no AudioInfo, bursty receive times."""
    path = tmp_path_factory.mktemp("stereo") / "robot_trunk1.bag"
    spec = BagSpec(
        label="trunk",
        embodiment="robot",
        sample_rate=44100,
        channels=2,
        audio_format="F32LE",
        audio_info=False,
        bursty=True,
        seed=3,
        **SMALL,
    )
    return write_bag(path, spec)


@pytest.fixture
def make_bag(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., BagTruth]:
    """Factory: ``make_bag(**spec_fields)`` writes a bag into a fresh folder.

    Frames default to 160x120; ``name=`` picks the file (or ROS 2 folder) name, which defaults
    to ``synthetic_<label>1`` (plus ``.bag`` for ROS 1). ``recorder=`` starts from that
    recorder's typical audio (:meth:`BagSpec.for_recorder`).
    """
    counter = itertools.count()

    def make(name: str | None = None, **fields: Any) -> BagTruth:
        recorder = fields.pop("recorder", "audio_common")
        spec = BagSpec.for_recorder(recorder, **{**SMALL, **fields})
        if name is None:
            name = f"synthetic_{spec.label}1" + (".bag" if spec.ros_version == 1 else "")
        folder: Path = tmp_path_factory.mktemp(f"bag{next(counter)}")
        return write_bag(folder / name, spec)

    return make

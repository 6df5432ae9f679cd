"""Shared builders for the label tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from contact_viewer.labels.schema import LabelFile
from contact_viewer.segments.params import ALGORITHM_VERSION, PRESETS
from contact_viewer.segments.segment import Segment

FINGERPRINT = {"size": 1234567, "blake2b_sampled": "0123456789abcdef0123456789abcdef"}
OTHER_FINGERPRINT = {"size": 7654321, "blake2b_sampled": "fedcba9876543210fedcba9876543210"}

SEGMENTS = (
    Segment(0.0, 1.5, False, "ambient"),
    Segment(1.5, 4.25, True, "leaf"),
    Segment(5.0, 6.0, False, "ambient"),
    Segment(6.0, 9.5, True, "leaf", "manual"),
)


def build_doc(**changes: Any) -> LabelFile:
    fields: dict[str, Any] = {
        "bag_name": "umass_tree1_robot_leaf2.bag",
        "fingerprint": FINGERPRINT,
        "label": "leaf",
        "preset": "paper",
        "params": PRESETS["paper"].to_dict(),
        "algorithm_version": ALGORITHM_VERSION,
        "segments": SEGMENTS,
        "created_at": "2025-05-01T10:00:00.000Z",
    }
    fields.update(changes)
    return LabelFile(**fields)


@pytest.fixture
def make_doc() -> Callable[..., LabelFile]:
    return build_doc

"""What a synthetic bag is asked to hold and what was planted (contact_viewer.synthetic.spec):
a spec that cannot be written is refused, and the planted proximity and force profiles
rise, hold and fall where the contacts are."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from contact_viewer.synthetic.spec import BagSpec, contact_level, force_level, samples_ns


def test_contact_level_ramps() -> None:
    level = contact_level([0.0, 2.75, 3.0, 4.0, 5.75, 7.0], ((3.0, 5.5),))
    np.testing.assert_allclose(level, [0.0, 0.5, 1.0, 1.0, 0.5, 0.0])


def test_force_level_is_zero_outside_contacts_and_full_inside() -> None:
    level = force_level([0.0, 2.99, 3.0, 3.075, 3.15, 4.0, 5.35, 5.5, 6.0], ((3.0, 5.5),))
    np.testing.assert_allclose(level, [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0, 0.0], atol=1e-12)
    # A contact shorter than two ramps peaks at its middle.
    short = force_level([1.0, 1.05, 1.1], ((1.0, 1.1),))
    np.testing.assert_allclose(short, [0.0, 1.0, 0.0], atol=1e-12)


def test_samples_ns_rounds_half_up_in_integers() -> None:
    assert samples_ns(1, 2) == 500_000_000
    assert samples_ns(1, 3) == 333_333_333  # 333333333.33 ns
    assert samples_ns(2, 3) == 666_666_667  # 666666666.67 ns
    assert samples_ns(1, 2_000_000_000) == 1  # half a nanosecond rounds up
    assert samples_ns(4096, 44100) == 92_879_819  # 92879818.59 ns
    np.testing.assert_array_equal(samples_ns(np.array([0, 22050]), 22050), [0, 1_000_000_000])


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"label": "ambient"}, "label="),
        ({"contacts": ((5.0, 4.0),)}, "contact"),
        ({"contacts": ((1.0, 20.0),)}, "contact"),
        ({"ros_version": 2, "compression": "lz4"}, "ROS 1"),
        ({"image_encoding": "yuv422"}, "image_encoding"),
    ],
)
def test_bad_spec_is_rejected(fields: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BagSpec(**fields)


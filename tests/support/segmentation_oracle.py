"""The segmentation's oracle checks: two results equal field by field, and the passes of the
real RMS envelope (``signals.envelope.rms``) over a signal counted."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt
import pytest

from contact_viewer.segments import resegment
from contact_viewer.segments.segment import SegmentationResult
from contact_viewer.signals import envelope as envelope_module


def count_rms_passes(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """A list that gets the samples of each RMS pass over a signal from now on, whether
    through ``segment_audio`` (``smoothed_envelope``: ``rms``) or ``segments.resegment``
    (``rms_blocks`` over blocks of the signal); the real functions compute the values."""
    calls: list[int] = []
    real, real_blocks = envelope_module.rms, envelope_module.rms_blocks

    def counted(y: npt.NDArray[np.floating], **kwargs: int) -> npt.NDArray[np.float32]:
        calls.append(int(np.asarray(y).size))
        return real(y, **kwargs)

    def counted_blocks(blocks: Iterable[npt.NDArray[np.floating]], **kwargs: int
                       ) -> npt.NDArray[np.float32]:
        held = list(blocks)
        calls.append(sum(int(b.size) for b in held))
        return real_blocks(held, **kwargs)

    monkeypatch.setattr(envelope_module, "rms", counted)
    monkeypatch.setattr(resegment, "rms_blocks", counted_blocks)
    return calls


def assert_same_result(got: SegmentationResult, want: SegmentationResult) -> None:
    """Every field of ``got`` equals ``want``'s, the arrays to the last bit and in dtype."""
    for f in dataclasses.fields(SegmentationResult):
        a, b = getattr(got, f.name), getattr(want, f.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
        else:
            assert a == b, f.name

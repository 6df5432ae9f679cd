"""The editing strip's data (``annotate.strip``): decimation, levels, colours, and a long
bag's payload (min/max buckets) from a real tune session of the planted bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tuning_session import open_tuning

from contact_viewer.annotate import strip
from contact_viewer.annotate.strip import FLOOR_DB, StripData, level_db, magma, min_max
from contact_viewer.session.settings import SessionSettings
from contact_viewer.synthetic import BagTruth


def test_min_max_keeps_every_extreme() -> None:
    values = np.array([3.0, -1.0, 2.0, 9.0, 0.0, 4.0, -7.0])
    lo, hi, size = min_max(values, 3)
    assert size == 3
    assert lo.tolist() == [-1.0, 0.0, -7.0] and hi.tolist() == [3.0, 9.0, -7.0]
    lo, hi, size = min_max(values, 100)  # more buckets than values: one value each
    assert size == 1 and lo.tolist() == hi.tolist() == values.tolist()


def test_levels_in_db_with_a_floor() -> None:
    assert level_db([1.0, 0.1, 0.01]).tolist() == pytest.approx([0.0, -20.0, -40.0])
    assert level_db([0.0, -1.0]).tolist() == [FLOOR_DB, FLOOR_DB]


def test_magma_runs_dark_to_light() -> None:
    rgb = magma(np.array([[0, 128, 255]], np.uint8))
    assert rgb.shape == (1, 3, 3) and rgb.dtype == np.uint8
    brightness = rgb[0].astype(int).sum(axis=1)
    assert brightness[0] < brightness[1] < brightness[2]
    assert rgb[0, 0].tolist() == [0, 0, 4] and rgb[0, 2].tolist() == [252, 253, 191]


def test_a_long_bags_envelope_and_force_come_as_buckets(leaf_bag: BagTruth, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    session = open_tuning(leaf_bag.path, SessionSettings(labels_dir=tmp_path), user="ana")
    full = StripData(session).payload()
    monkeypatch.setattr(strip, "MAX_ENVELOPE_POINTS", 200)
    monkeypatch.setattr(strip, "MAX_FORCE_POINTS", 100)
    small = StripData(session).payload()
    env, whole = small["envelope"], full["envelope"]
    assert "db" not in env and len(env["min_db"]) == len(env["max_db"]) <= 100
    assert max(env["max_db"]) == max(whole["db"]) and min(env["min_db"]) == min(whole["db"])
    frames = len(whole["db"])
    assert env["dt_s"] * len(env["max_db"]) >= frames * whole["dt_s"]  # the buckets cover it
    force = small["force"]
    assert len(force["t_s"]) == len(force["max_n"]) <= 50
    assert max(force["max_n"]) == max(full["force"]["n"])
    # The mel's extent covers the audio, on the same seconds as the envelope.
    assert small["mel"]["t0_s"] < whole["t0_s"] < small["mel"]["t1_s"]


def test_an_interval_is_sent_as_its_fields() -> None:
    """interval_json is dataclasses.asdict of a Segment (every field, unrounded, in order):
    the page's intervals are what they were."""
    import dataclasses

    from contact_viewer.annotate.strip import interval_json
    from contact_viewer.segments.segment import Segment

    seg = Segment(1.0000004, 2.5, True, "twig", "manual")
    assert interval_json(seg) == dataclasses.asdict(seg)
    assert list(interval_json(seg)) == [f.name for f in dataclasses.fields(Segment)]

"""The aligned strip's rows (``viewer.strip``): a lane's intervals as series, a split as two,
gaps between intervals, values onto a band."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from contact_viewer.viewer import strip

PALETTE = {"leaf": (67, 160, 71), "ambient": (120, 144, 156), "leaf (manual)": (67, 160, 71)}


def _series(times: list[int], states: list[str]) -> dict[tuple[str, int], list[tuple[int, float]]]:
    t, values = strip.lane_rows(times, states, PALETTE, level=6.0)
    out: dict[tuple[str, int], list[tuple[int, float]]] = {}
    for j, column in enumerate(strip.lane_columns(PALETTE)):
        out[column] = [(int(t[i]), float(v)) for i, v in enumerate(values[:, j])]
    return out


def test_each_interval_is_its_series_at_the_level_then_a_gap() -> None:
    series = _series([0, 10, 20, 30], ["ambient", "leaf", "", ""])
    ambient = [(t, v) for t, v in series[("ambient", 0)] if not np.isnan(v)]
    leaf = [(t, v) for t, v in series[("leaf", 1)] if not np.isnan(v)]
    assert ambient == [(0, 6.0), (10, 6.0)] and leaf == [(10, 6.0), (20, 6.0)]
    # after its end, a NaN row: the next interval of that series is a line of its own
    assert np.isnan(series[("leaf", 1)][5][1]) and series[("leaf", 1)][5][0] == 20


def test_a_split_is_two_intervals_in_two_shades() -> None:
    # leaf 0-10 and leaf 10-20 (a split at 10): one shade each, the boundary in both
    series = _series([0, 10, 20], ["leaf", "leaf", ""])
    first = [t for t, v in series[("leaf", 0)] if not np.isnan(v)]
    second = [t for t, v in series[("leaf", 1)] if not np.isnan(v)]
    assert first == [0, 10] and second == [10, 20]


def test_manual_intervals_are_thinner_and_shades_lighter() -> None:
    assert strip.MANUAL_LANE_WIDTH < strip.LANE_WIDTH
    assert strip.shade((67, 160, 71)) == (142, 198, 145)
    assert strip.shade((10, 20, 30, 115))[3] == 115  # alpha kept
    assert all(c[3] == strip.PREVIOUS_ALPHA for c in strip.dimmed(PALETTE).values())


def test_unknown_states_and_no_intervals_give_no_rows() -> None:
    t, values = strip.lane_rows([0, 5], ["something else", ""], PALETTE, level=6.0)
    assert t.size == 0 and values.shape == (0, len(strip.lane_columns(PALETTE)))


def test_values_onto_a_band() -> None:
    assert strip.to_band([0.0, 1.0, 2.0], (30.0, 54.0), 2.0).tolist() == [30.0, 42.0, 54.0]
    assert strip.to_band([0.0, 0.0], (30.0, 54.0), 0.0).tolist() == [30.0, 30.0]


def test_the_rows_sit_above_0_db_apart() -> None:
    levels = sorted(strip.LANE_LEVELS.values())
    bands = [strip.FORCE_BAND, strip.PROBABILITY_BAND]
    assert levels[0] > 0 and all(b - a >= 6.0 for a, b in itertools.pairwise(levels))
    for low, high in bands:
        assert low < high and not any(low <= v <= high for v in levels)
    assert strip.FORCE_BAND[1] < strip.PROBABILITY_BAND[0]
    assert pytest.approx(strip.to_band([1.0], strip.PROBABILITY_BAND, 1.0)[0]) == 96.0

"""The on-disk cache: hits return identical predictions, fast; any change misses."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from contact_viewer.model import ModelCache, load_model, predict_windows, train_model
from contact_viewer.model.cache import ENV_VAR, default_cache_dir
from contact_viewer.segments.windows import plan_windows


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory,
              synth_audio: Callable[..., object]) -> Path:
    s = synth_audio("twig", "probe", 22050, 4, duration_s=4.0)
    out = tmp_path_factory.mktemp("m")
    train_model("features", [("a", s.audio, s.sr, plan_windows(s.duration_s, s.segments))],
                out_dir=out, epochs=3, val_fraction=0.0)
    return out


def test_hit_is_identical(model_dir: Path, tmp_path: Path,
                          synth_audio: Callable[..., object]) -> None:
    # How fast a hit is: benchmarks/bench_model.py (features_model_cached_rerun_15s_ms).
    s = synth_audio("twig", "robot", 22050, 5, duration_s=15.0)
    wins = plan_windows(s.duration_s, s.segments)
    model = load_model(model_dir)
    cache = ModelCache(tmp_path / "cache")
    key = {"bag": {"size": 123, "blake2b_sampled": "abc"}}
    first = predict_windows(model, s.audio, s.sr, wins, cache_key=key, cache=cache)
    assert not first.from_cache
    again = predict_windows(model, s.audio, s.sr, wins, cache_key=key, cache=cache)
    assert again.from_cache
    np.testing.assert_array_equal(again.probabilities, first.probabilities)
    np.testing.assert_array_equal(again.predicted, first.predicted)


def test_changes_miss(model_dir: Path, tmp_path: Path,
                      synth_audio: Callable[..., object]) -> None:
    s = synth_audio("twig", "probe", 22050, 6, duration_s=5.0)
    wins = plan_windows(s.duration_s, s.segments)
    model = load_model(model_dir)
    cache = ModelCache(tmp_path)
    key = {"bag": "x"}
    predict_windows(model, s.audio, s.sr, wins, cache_key=key, cache=cache)
    assert predict_windows(model, s.audio, s.sr, wins, cache_key=key, cache=cache).from_cache
    other_windows = plan_windows(s.duration_s, s.segments, stride_s=0.8)
    assert not predict_windows(model, s.audio, s.sr, other_windows, cache_key=key,
                               cache=cache).from_cache
    assert not predict_windows(model, s.audio, s.sr, wins, cache_key={"bag": "y"},
                               cache=cache).from_cache
    assert not predict_windows(model, s.audio, s.sr, wins, cache_key=key, cache=cache,
                               noise_ref=s.noise_ref).from_cache
    # No key: never cached.
    assert not predict_windows(model, s.audio, s.sr, wins, cache=cache).from_cache


def test_damaged_entry_is_a_miss(tmp_path: Path) -> None:
    cache = ModelCache(tmp_path)
    key = {"a": 1}
    path = cache.put("predictions", key, {"probabilities": np.ones((2, 4), np.float32)})
    assert path is not None
    np.testing.assert_array_equal(cache.get("predictions", key)["probabilities"],  # type: ignore[index]
                                  np.ones((2, 4)))
    path.write_bytes(b"broken")
    assert cache.get("predictions", key) is None


def test_default_dir_follows_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path
                                         ) -> None:
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c"
    monkeypatch.delenv(ENV_VAR)
    assert default_cache_dir() == Path.home() / ".cache" / "contact-viewer"

"""The model pass over real (synthetic) bags: windows and truth, frames, predictions, cache."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile as sf
from model_pass import predict_bag, prepare_bag

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.errors import ModelError
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.store import label_path, save_labels
from contact_viewer.model import ModelCache, ModelConfig, load_model
from contact_viewer.model.bagpass import predict_session, prepare_session
from contact_viewer.model.features import feature_names
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import plan_windows
from contact_viewer.session.analysis import AnalysisSettings
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S


def random_features_model(directory: Path, seed: int = 0, **config: Any) -> Path:
    """A features model with random weights, saved the way training saves one (no torch)."""
    from safetensors.numpy import save_file

    cfg = ModelConfig(kind="features", hidden=(8,), **config)
    d = len(feature_names(cfg))
    rng = np.random.default_rng(seed)
    sizes = [d, *cfg.hidden, len(cfg.classes)]
    tensors = {"feature_mean": np.zeros(d, np.float32), "feature_std": np.full(d, 10.0, np.float32)}
    for i in range(len(sizes) - 1):
        tensors[f"linears.{i}.weight"] = rng.standard_normal((sizes[i + 1], sizes[i])).astype(np.float32)
        tensors[f"linears.{i}.bias"] = rng.standard_normal(sizes[i + 1]).astype(np.float32)
    cfg.save(directory)
    save_file(tensors, str(directory / "model.safetensors"))
    return directory


def write_label_file(truth: BagTruth, segments: list[Segment]) -> Path:
    """A label file beside the bag holding ``segments`` (seconds from the first message)."""
    path = label_path(truth.path)
    save_labels(path, LabelFile(bag_name=truth.path.name, fingerprint=fingerprint(truth.path).to_dict(),
                                label=truth.label, preset=None, params=SegmentationParams().to_dict(),
                                algorithm_version=1, segments=tuple(segments)))
    return path


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """6 s probe twig bag, one contact, 160x120 rgb8 camera."""
    from contact_viewer.synthetic import BagSpec, write_bag

    path = tmp_path_factory.mktemp("bagpass") / "probe_twig1.bag"
    return write_bag(path, BagSpec(label="twig", duration_s=6.0, contacts=((1.6, 3.4),),
                                   width=160, height=120, seed=5))


@pytest.fixture(scope="module")
def features_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return random_features_model(tmp_path_factory.mktemp("features"), seed=1)


def test_windows_truth_from_the_label_file_intervals(short_bag: BagTruth, tmp_path: Path) -> None:
    # Odd intervals (not the planted ones) so the truth can only come from this file.
    segments = [Segment(0.0, 2.05, False, "ambient", "manual"),
                Segment(2.05, 3.3, True, "leaf", "manual"),
                Segment(3.3, 4.0, True, "unknown", "manual"),
                Segment(4.0, 5.9, True, "trunk", "manual")]
    labels_dir = tmp_path / "labels"
    path = label_path(short_bag.path, labels_dir)
    save_labels(path, LabelFile(bag_name=short_bag.path.name,
                                fingerprint=fingerprint(short_bag.path).to_dict(), label="twig",
                                preset=None, params=SegmentationParams().to_dict(),
                                algorithm_version=1, segments=tuple(segments)))
    prepared = prepare_bag(short_bag.path, window_s=0.8, stride_s=0.4, labels_dir=labels_dir)
    assert prepared.truth_source == "label_file" and prepared.label_file == path
    offset = (short_bag.audio_t0_ns - short_bag.start_ns) / NS_PER_S
    assert offset == pytest.approx(prepared.offset_s) and offset > 0
    duration = short_bag.n_audio_samples / short_bag.sample_rate
    wins = prepared.windows
    assert len(wins) == int(np.floor((duration - 0.8) / 0.4 + 1e-9)) + 1
    assert wins[-1].end_s <= duration + 1e-9, "windows past the end are skipped"
    for w in wins:
        a, b = w.start_s + offset, w.end_s + offset  # the label file's time base
        cover = {s.label: max(0.0, min(b, s.end_s) - max(a, s.start_s)) for s in segments}
        best = max(cover, key=lambda k: cover[k])
        expected = best if cover[best] >= 0.4 - 1e-9 and best != "unknown" else None
        assert w.truth == expected, (w, cover)
    assert {w.truth for w in wins} == {"ambient", "leaf", "trunk", None}


def test_truth_from_segmentation_without_a_label_file(short_bag: BagTruth) -> None:
    prepared = prepare_bag(short_bag.path, window_s=0.8, stride_s=0.4)
    assert prepared.truth_source == "segmentation" and prepared.label_file is None
    contact = [w for w in prepared.windows if w.truth == "twig"]
    a, b = short_bag.contacts_s[0]
    offset = prepared.offset_s
    assert contact and all(a - 0.4 <= w.center_s + offset <= b + 0.4 for w in contact)
    # The windows plan_windows gives on the analysis' intervals, on the audio's time base.
    assert prepared.data.audio is not None
    again = plan_windows(prepared.data.audio.duration_s,
                         [s.shifted(-offset) for s in prepared.segments], window_s=0.8,
                         stride_s=0.4)
    assert again == prepared.windows


def test_predict_bag_cache_hit_is_identical(short_bag: BagTruth, features_dir: Path,
                                            tmp_path: Path) -> None:
    model = load_model(features_dir)
    cache = ModelCache(tmp_path / "cache")
    session = BagSession.open(short_bag.path)
    data = session.data
    first = predict_session(session, model, cache=cache)
    assert session.predictions is first
    assert not first.from_cache and len(first) == len(first.truth) > 10
    assert first.predictions.probabilities.shape == (len(first), 4)
    hit = predict_bag(short_bag.path, model, cache=cache)
    assert hit.from_cache
    np.testing.assert_array_equal(hit.predictions.probabilities, first.predictions.probabilities)
    # Other segmentation thresholds change the truth, not the model's input: still a hit.
    tuned = SessionSettings(analysis=AnalysisSettings(params=SegmentationParams().replace(
        alpha_offset=0.5)))
    assert predict_session(BagSession(data, tuned), model, cache=cache).from_cache
    # Another stride is another window grid: a miss.
    other = predict_session(BagSession(data), model, cache=cache, stride_s=0.2)
    assert data.audio is not None
    # Windows that fit: starts 0, 0.2, ... with start + 0.8 <= the audio's duration.
    fitting = int(np.floor((data.audio.duration_s - 0.8 + 1e-9) / 0.2)) + 1
    assert not other.from_cache and len(other) == fitting
    assert len(first) == int(np.floor((data.audio.duration_s - 0.8 + 1e-9) / 0.4)) + 1


def test_noise_reference_is_resampled_and_keyed(short_bag: BagTruth, features_dir: Path,
                                                tmp_path: Path) -> None:
    from contact_viewer.synthetic.sounds import background_noise

    ref = tmp_path / "humming.wav"
    sf.write(ref, background_noise(16000, 8000, embodiment="probe", rng=np.random.default_rng(1)),
             8000)
    model = load_model(features_dir)
    cache = ModelCache(tmp_path / "cache")
    # Given (empty) intervals skip the segmentation (which would denoise with the reference).
    plain_session = BagSession.open(short_bag.path)
    plain_session.use_segments(())
    plain = predict_session(plain_session, model, cache=cache)
    with_ref_session = BagSession(plain_session.data, SessionSettings(
        analysis=AnalysisSettings(noise_ref=ref)))
    with_ref_session.use_segments(())
    prepared = prepare_session(with_ref_session, window_s=0.8, stride_s=0.4)
    assert prepared.noise_ref is not None and len(prepared.noise_ref) == pytest.approx(
        2 * short_bag.sample_rate, abs=2)
    with_ref = predict_session(with_ref_session, model, cache=cache)
    assert not with_ref_session.analysed and not plain_session.analysed
    assert not with_ref.from_cache and with_ref.noise_ref == ref
    assert not np.allclose(with_ref.predictions.probabilities, plain.predictions.probabilities)


def test_image_model_on_a_bag_without_camera(make_bag: Callable[..., BagTruth],
                                             tmp_path: Path) -> None:
    no_camera = make_bag(image_encoding=None, duration_s=3.0, contacts=((1.0, 2.0),))
    model = load_model(random_features_model(tmp_path / "m", features=_image_stats()))
    with pytest.raises(ModelError, match="no camera"):
        predict_bag(no_camera.path, model)


def test_image_model_reads_frames_once_and_not_on_a_hit(short_bag: BagTruth,
                                                        tmp_path: Path) -> None:
    model = load_model(random_features_model(tmp_path / "m", features=_image_stats()))
    cache = ModelCache(tmp_path / "cache")
    first = predict_bag(short_bag.path, model, cache=cache)
    assert first.frames_read and not first.from_cache
    hit = predict_bag(short_bag.path, model, cache=cache)
    assert hit.from_cache and not hit.frames_read


def _image_stats() -> Any:
    from contact_viewer.model import FeatureSettings

    return FeatureSettings(image_stats=True)


# -- fusion through the user's path (tiny random encoders, one short bag) ---------------------


def test_fusion_train_evaluate_and_view_through_the_cli(
        tiny_encoders: Any, short_bag: BagTruth, make_bag: Callable[..., BagTruth],
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from contact_viewer.cli import main

    monkeypatch.setenv("CONTACT_VIEWER_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "fusion"
    assert main(["train", str(short_bag.path), "--kind", "fusion", "--out", str(out),
                 *tiny_encoders.fusion_args(tmp_path, vit=True),
                 "--epochs", "2", "--val", "0", "--allow-missing-class"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["fusion"]["input_dims"] == {"ast": 32, "clap": 16, "vit": 32}
    report = tmp_path / "report"
    assert main(["evaluate", str(short_bag.path), "--model", str(out), "--no-viewer",
                 "--out", str(report)]) == 0
    rows = (report / "predictions.csv").read_text().splitlines()
    n = len(prepare_bag(short_bag.path, window_s=0.8, stride_s=0.4).windows)
    assert len(rows) == n + 1
    # The view with --model (frames are read for ViT; the evaluate run filled the cache).
    assert main([str(short_bag.path), "--model", str(out), "--save", str(tmp_path / "v.rrd")]) == 0
    assert "[cached]" in capsys.readouterr().out
    # A bag without a camera: the library's ModelError, one line, exit 4.
    no_camera = make_bag(image_encoding=None, duration_s=3.0, contacts=((1.0, 2.0),))
    assert main(["evaluate", str(no_camera.path), "--model", str(out), "--no-viewer"]) == 4
    err = capsys.readouterr().err
    assert "needs camera images" in err and "Traceback" not in err

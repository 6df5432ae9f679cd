"""Dataset export: the window rule, nearest frames, 16 kHz WAVs, leak-free splits."""

from __future__ import annotations

import csv
import io
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile as sf
from PIL import Image

from contact_viewer.cli import main
from contact_viewer.commands.dataset import DatasetSettings, build_dataset
from contact_viewer.commands.dataset_manifest import COLUMNS, MANIFEST
from contact_viewer.labels.edits import EditSession
from contact_viewer.labels.store import label_path, load_labels, save_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.session.split import specimen_of
from contact_viewer.signals.denoise import denoise, load_noise_reference
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import ImageFrame
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag
from contact_viewer.synthetic.demo import write_noise_references

SPEC: dict[str, Any] = {"width": 64, "height": 48, "duration_s": 8.0,
                        "contacts": ((2.0, 4.0), (5.5, 7.0))}


@pytest.fixture(autouse=True)
def _no_user_labels(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, BagTruth]:
    """Four bags: a ROS 1 raw-rgb8 leaf bag with a hand-corrected label file, a ROS 2 JPEG
    twig bag, and two splits of one trunk specimen (at 30 fps, as recorded)."""
    root = tmp_path_factory.mktemp("dataset_bags")
    truths = {
        "leaf": write_bag(root / "probe_leaf1.bag", BagSpec(label="leaf", seed=1, **SPEC)),
        "twig": write_bag(root / "probe_twig1", BagSpec(label="twig", seed=2, ros_version=2,
                                                        image_encoding="jpeg", **SPEC)),
        "trunk0": write_bag(root / "umass_tree1_robot_trunk2_split_0.bag",
                            BagSpec(label="trunk", seed=3, embodiment="robot", **SPEC)),
        "trunk1": write_bag(root / "umass_tree1_robot_trunk2_split_1.bag",
                            BagSpec(label="trunk", seed=4, embodiment="robot", **SPEC)),
    }
    leaf = truths["leaf"].path
    assert main(["segment", str(leaf)]) == 0
    doc = load_labels(label_path(leaf), expected_fingerprint=None)
    assert doc is not None
    session = EditSession(doc, user="tester")
    contact = next(s for s in doc.segments if s.contact)
    session.apply("set_end", t=contact.start_s + 1.0)  # a shorter, manual contact
    save_labels(label_path(leaf), session.doc)
    return truths


@pytest.fixture(scope="module")
def built(bags: dict[str, BagTruth], tmp_path_factory: pytest.TempPathFactory
          ) -> tuple[Path, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("dataset") / "ds"
    settings = DatasetSettings(split=0.5, seed=0, group="bag", window_rule="inside")
    result = build_dataset([b.path for b in bags.values()], out, AnalysisSettings(),
                           settings=settings)
    assert result.errors == []
    assert result.manifest == out / MANIFEST
    return out, _rows(out)


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / MANIFEST).open(newline="") as f:
        return list(csv.DictReader(f))


def _segments_of(truth: BagTruth) -> tuple[Segment, ...]:
    doc = load_labels(label_path(truth.path), expected_fingerprint=None)
    if doc is not None:
        return doc.segments
    return analyze(read_bag(truth.path)).segments


def _frames(truth: BagTruth) -> dict[int, ImageFrame]:
    frames: dict[int, ImageFrame] = {}

    def keep(frame: ImageFrame) -> None:
        frames.setdefault(frame.t_ns, frame)

    read_bag(truth.path, frame_sink=keep)
    return frames


def test_manifest_columns_follow_the_authors_layout(built: tuple[Path, list[dict[str, str]]]
                                                    ) -> None:
    out, rows = built
    header = (out / MANIFEST).read_text().splitlines()[0].split(",")
    assert header[:3] == ["audio_file", "image_file", "category"]
    assert header == [*COLUMNS, "split"]
    assert {r["category"] for r in rows} == {"leaf", "twig", "trunk", "ambient"}
    assert {r["embodiment"] for r in rows} == {"probe", "robot"}
    for r in rows:
        assert (out / r["audio_file"]).is_file() and (out / r["image_file"]).is_file()
        tag = "ambient" if r["category"] == "ambient" else "contact"
        assert r["audio_file"].endswith(f"_{tag}.wav")
        assert Path(r["image_file"]).stem == Path(r["audio_file"]).stem


def test_windows_lie_inside_one_interval(bags: dict[str, BagTruth],
                                         built: tuple[Path, list[dict[str, str]]]) -> None:
    _, rows = built
    for truth in bags.values():
        segments = _segments_of(truth)
        mine = [r for r in rows if r["bag"] == truth.path.name]
        assert mine
        for r in mine:
            seg = segments[int(r["segment"])]
            start, end = float(r["t_start_s"]), float(r["t_end_s"])
            assert end - start == pytest.approx(0.8, abs=1e-6)
            assert seg.start_s - 1e-6 <= start and end <= seg.end_s + 1e-6
            assert r["category"] == seg.label and r["source"] == seg.source
        # Every grid window that fits inside an interval is there (none lost at the ends).
        offset = (truth.audio_t0_ns - truth.start_ns) / 1e9
        audio_end = offset + truth.n_audio_samples / truth.sample_rate
        for i, seg in enumerate(segments):
            starts = offset + 0.4 * np.arange(100)
            fits = (starts >= seg.start_s - 1e-6) & (starts + 0.8 <= seg.end_s + 1e-6) & (
                starts + 0.8 <= audio_end - 1e-3)
            assert sum(int(r["segment"]) == i for r in mine) == int(fits.sum()), (truth, i)
    leaf = [r for r in rows if r["bag"] == "probe_leaf1.bag"]
    assert {r["source"] for r in leaf} == {"auto", "manual"}  # the label file was used
    manual = [r for r in leaf if r["source"] == "manual" and r["category"] == "leaf"]
    assert manual and max(float(r["t_end_s"]) for r in manual) <= 3.05  # shortened contact


def _cover(segments: tuple[Segment, ...], label: str, start: float, end: float) -> float:
    """Seconds of [start, end) inside intervals labelled ``label`` (they do not overlap)."""
    return sum(max(0.0, min(end, s.end_s) - max(start, s.start_s)) for s in segments
               if s.label == label)


@pytest.fixture(scope="module")
def majority(bags: dict[str, BagTruth], tmp_path_factory: pytest.TempPathFactory
             ) -> list[dict[str, str]]:
    out = tmp_path_factory.mktemp("dataset_majority") / "ds"
    result = build_dataset([b.path for b in bags.values()], out, AnalysisSettings())
    assert result.errors == [] and DatasetSettings().window_rule == "majority"
    return _rows(out)


def test_majority_windows_hold_half_of_their_class(
        bags: dict[str, BagTruth], built: tuple[Path, list[dict[str, str]]],
        majority: list[dict[str, str]]) -> None:
    _, inside = built
    straddling = 0
    for truth in bags.values():
        segments = _segments_of(truth)
        mine = [r for r in majority if r["bag"] == truth.path.name]
        for r in mine:
            start, end = float(r["t_start_s"]), float(r["t_end_s"])
            here = _cover(segments, r["category"], start, end)
            assert here >= 0.4 - 1e-6, r
            others = {s.label for s in segments} - {r["category"]}
            assert all(_cover(segments, c, start, end) < 0.4 - 1e-6 for c in others), r
            seg = segments[int(r["segment"])]
            straddling += not (seg.start_s - 1e-6 <= start and end <= seg.end_s + 1e-6)
        # Every window the inside rule exports, the majority rule exports with the same class.
        pairs = {(r["t_start_s"], r["category"]) for r in mine}
        assert {(r["t_start_s"], r["category"]) for r in inside
                if r["bag"] == truth.path.name} <= pairs
    assert straddling > 0, "majority also exports windows across an onset"


def test_dataset_train_and_evaluate_label_the_same_windows(
        bags: dict[str, BagTruth], majority: list[dict[str, str]], tmp_path: Path) -> None:
    """One rule: the windows ``dataset`` exports are those ``train`` learns from and
    ``evaluate`` scores, with the same class."""
    from model_pass import prepare_bag

    for truth in bags.values():
        prepared = prepare_bag(truth.path, window_s=0.8, stride_s=0.4)
        trained = {(f"{w.start_s + prepared.offset_s:.6f}", w.truth) for w in prepared.windows
                   if w.truth is not None}
        exported = {(r["t_start_s"], r["category"]) for r in majority
                    if r["bag"] == truth.path.name}
        assert exported == trained, truth.path.name


def test_each_image_is_the_frame_nearest_the_window_centre(
        bags: dict[str, BagTruth], built: tuple[Path, list[dict[str, str]]]) -> None:
    out, rows = built
    for name in ("twig", "leaf"):
        truth = bags[name]
        frames = _frames(truth)
        times = truth.image_times_ns
        mine = [r for r in rows if r["bag"] == truth.path.name]
        centres = np.array([truth.start_ns + round((float(r["t_start_s"]) + float(r["t_end_s"]))
                                                   / 2 * 1e9) for r in mine], np.int64)
        dist = np.abs(times[None, :] - centres[:, None])
        expected = times[np.argmin(dist, axis=1)]
        assert len(set(expected.tolist())) == len(mine)  # no two windows share a frame
        for r, t in zip(mine, expected.tolist(), strict=True):
            written = (out / r["image_file"]).read_bytes()
            frame = frames[t]
            if name == "twig":  # JPEG in the bag: copied byte for byte
                assert frame.encoded is not None and written == bytes(frame.encoded)
            else:  # raw frames: encoded; it is closer to this frame than to any other
                pixels = np.asarray(Image.open(io.BytesIO(written)), np.float64)
                errors = {ft: np.abs(pixels - np.asarray(f.pixels, np.float64)).mean()
                          for ft, f in frames.items()}
                assert errors[t] < 10.0  # JPEG q90 of a 64x48 picture
                assert errors[t] <= min(errors.values()) + 1e-9


def test_wavs_are_16k_mono_window_length(built: tuple[Path, list[dict[str, str]]]) -> None:
    out, rows = built
    for r in rows:
        info = sf.info(str(out / r["audio_file"]))
        assert (info.samplerate, info.channels, info.frames) == (16000, 1, 12800)
    contact = [r for r in rows if r["category"] != "ambient"]
    ambient = [r for r in rows if r["category"] == "ambient"]

    def rms(r: dict[str, str]) -> float:
        y, _ = sf.read(str(out / r["audio_file"]))
        return float(np.sqrt(np.mean(y ** 2)))

    # The right stretch of audio was cut: contact windows are far louder than quiet ones.
    assert min(map(rms, contact)) > 3 * max(map(rms, ambient))


def test_split_keeps_each_bag_on_one_side(built: tuple[Path, list[dict[str, str]]]) -> None:
    _, rows = built
    sides: dict[str, set[str]] = {}
    for r in rows:
        sides.setdefault(r["bag"], set()).add(r["split"])
    assert all(len(s) == 1 for s in sides.values()), sides
    assert {r["split"] for r in rows} == {"train", "val"}


def test_specimen_groups(bags: dict[str, BagTruth], tmp_path: Path) -> None:
    assert specimen_of("umass_tree1_robot_leaf2_split_3.bag") == "umass_tree1_robot_leaf2"
    assert specimen_of("umass_tree1_robot_leaf2.bag") == "umass_tree1_robot_leaf2"
    assert specimen_of("letwig1.4.bag") == "letwig1"
    assert specimen_of("orchard_trunk3_02.mcap") == "orchard_trunk3"
    assert specimen_of("rosbag_leaf") == "rosbag_leaf"
    for seed in range(6):
        result = build_dataset([b.path for b in bags.values()], tmp_path / f"s{seed}",
                               AnalysisSettings(),
                               settings=DatasetSettings(split=0.3, seed=seed, group="specimen"))
        trunk = {r.split for r in result.rows if "trunk2_split" in r.bag}
        assert len(trunk) == 1  # both splits of the one trunk specimen on one side
        assert {r.split for r in result.rows} == {"train", "val"}


def test_output_is_deterministic(bags: dict[str, BagTruth], tmp_path: Path) -> None:
    paths = [b.path for b in bags.values()]
    settings = DatasetSettings(split=0.25, seed=1)
    build_dataset(paths, tmp_path / "a", AnalysisSettings(), settings=settings)
    build_dataset(paths[::-1], tmp_path / "b", AnalysisSettings(), settings=settings)
    assert (tmp_path / "a" / MANIFEST).read_bytes() == (tmp_path / "b" / MANIFEST).read_bytes()
    for sub in ("audio", "images"):
        names = sorted(p.name for p in (tmp_path / "a" / sub).iterdir())
        assert names == sorted(p.name for p in (tmp_path / "b" / sub).iterdir())
        for name in names:
            assert (tmp_path / "a" / sub / name).read_bytes() == (
                tmp_path / "b" / sub / name).read_bytes()


def test_noise_reference_denoises_the_whole_recording_once(
        bags: dict[str, BagTruth], tmp_path: Path) -> None:
    truth = bags["twig"]
    ref = write_noise_references(tmp_path / "refs")[0]  # humming.wav, probe noise
    result = build_dataset([truth.path], tmp_path / "dn", AnalysisSettings(noise_ref=ref))
    plain = build_dataset([truth.path], tmp_path / "plain", AnalysisSettings())
    # The segmentation ran on the denoised signal too, so the windows may differ a little.
    common = {r.audio_file for r in plain.rows}
    assert len(common & {r.audio_file for r in result.rows}) > len(plain.rows) // 2

    data = read_bag(truth.path)
    assert data.audio is not None
    sr = data.audio.sample_rate
    whole = denoise(data.audio.mono, sr, load_noise_reference(ref, sr))
    import soxr

    expected16 = soxr.resample(whole, sr, 16000)
    checked = 0
    for r in result.rows[::5]:
        got, _ = sf.read(str(tmp_path / "dn" / r.audio_file), dtype="float32")
        start = round((r.t_start_s - data.audio_offset_s) * 16000)
        want = np.clip(expected16[start:start + got.size], -1, 1)
        assert np.abs(got - want).max() < 2 / 32768  # PCM16 rounding only
        if r.audio_file in common:
            raw, _ = sf.read(str(tmp_path / "plain" / r.audio_file), dtype="float32")
            assert np.abs(got - raw).max() > 1e-3  # and it did change the audio
            checked += 1
    assert checked


def test_cli_writes_and_refuses_to_overwrite(bags: dict[str, BagTruth], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(bags["trunk0"].path, folder / bags["trunk0"].path.name)
    out = tmp_path / "out"
    assert main(["dataset", str(folder), "--out", str(out), "--window", "1.0",
                 "--stride", "0.5"]) == 0
    rows = _rows(out)
    assert rows and "split" not in rows[0]
    assert all(float(r["t_end_s"]) - float(r["t_start_s"]) == pytest.approx(1.0) for r in rows)
    assert sf.info(str(out / rows[0]["audio_file"])).frames == 16000
    capsys.readouterr()
    assert main(["dataset", str(folder), "--out", str(out)]) == 1
    assert "--overwrite" in capsys.readouterr().err
    assert main(["dataset", str(folder), "--out", str(out), "--overwrite"]) == 0
    # The old windows (1.0 s on a 0.5 s grid) are gone: exactly the new manifest's files.
    new_rows = _rows(out)
    assert len(new_rows) > len(rows)
    assert {f"audio/{p.name}" for p in (out / "audio").iterdir()} == {
        r["audio_file"] for r in new_rows}

"""Segmentation of generated bags against their planted contacts, via analyze() and the CLI."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.segments.params import PRESETS, SegmentationParams
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

CLI = [str(Path(sys.executable).with_name("contact-viewer"))]
TOLERANCE_S = 0.05
CONTACTS = ((2.0, 4.0), (5.5, 7.0))
SMALL: dict[str, Any] = {"width": 160, "height": 120, "image_encoding": None}


def _cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=120)


def _segment_json(*args: str | Path) -> Any:
    proc = _cli("segment", "--json", *args)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    return json.loads(proc.stdout)


def _contacts(segments: list[dict[str, Any]]) -> list[tuple[float, float]]:
    return [(s["start_s"], s["end_s"]) for s in segments if s["contact"]]


def _assert_matches(found: list[tuple[float, float]],
                    planted: tuple[tuple[float, float], ...]) -> None:
    assert len(found) == len(planted), (found, planted)
    for (s, e), (ps, pe) in zip(found, planted, strict=True):
        assert abs(s - ps) <= TOLERANCE_S and abs(e - pe) <= TOLERANCE_S, (found, planted)


@pytest.fixture(scope="module")
def class_bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, BagTruth]:
    folder = tmp_path_factory.mktemp("classes")
    return {label: write_bag(folder / f"probe_{label}1.bag",
                             BagSpec(label=label, contacts=CONTACTS, duration_s=8.5, seed=i,
                                     **SMALL))
            for i, label in enumerate(("leaf", "twig", "trunk"))}


@pytest.mark.parametrize("label", ["leaf", "twig", "trunk"])
def test_analyze_finds_the_planted_contacts(label: str, class_bags: dict[str, BagTruth]) -> None:
    truth = class_bags[label]
    data = read_bag(truth.path)
    analysis = analyze(data)

    assert analysis.label == label and analysis.embodiment == "probe"
    contacts = [s for s in analysis.segments if s.contact]
    assert {s.label for s in contacts} == {label}
    _assert_matches([(s.start_s, s.end_s) for s in contacts], truth.contacts_s)
    # Times are from the bag's first message: the segmentation's own times shifted exactly.
    assert analysis.segmentation is not None
    offset = (truth.audio_t0_ns - truth.start_ns) / 1e9
    assert data.audio_offset_s == pytest.approx(offset)
    assert [s.start_s for s in analysis.segments] == pytest.approx(
        [s.start_s + offset for s in analysis.segmentation.segments])
    # Non-contact intervals are ambient and lie outside the contacts.
    quiet = [s for s in analysis.segments if not s.contact]
    assert quiet and {s.label for s in quiet} == {"ambient"}
    for q in quiet:
        assert all(q.end_s <= c.start_s or q.start_s >= c.end_s for c in contacts)
    assert analysis.warnings == []


def test_cli_segment_json_for_every_class(class_bags: dict[str, BagTruth]) -> None:
    labels = ["leaf", "twig", "trunk"]
    docs = _segment_json(*(class_bags[label].path for label in labels))
    assert isinstance(docs, list) and len(docs) == 3
    for label, doc in zip(labels, docs, strict=True):
        assert {"label", "params", "segments"} <= set(doc)
        assert doc["label"] == label
        assert doc["params"] == SegmentationParams().to_dict()
        for seg in doc["segments"]:
            assert set(seg) == {"start_s", "end_s", "contact", "label"}
            assert seg["end_s"] > seg["start_s"]
            assert seg["label"] == (label if seg["contact"] else "ambient")
        starts = [s["start_s"] for s in doc["segments"]]
        assert starts == sorted(starts)
        _assert_matches(_contacts(doc["segments"]), class_bags[label].contacts_s)


def test_ros2_stereo_bursty_bags(class_bags: dict[str, BagTruth], mcap_bag: BagTruth,
                                 stereo_f32_bag: BagTruth) -> None:
    """Other containers and audio layouts give the same intervals."""
    twig = analyze(read_bag(mcap_bag.path))
    assert twig.label == "twig"
    _assert_matches([(s.start_s, s.end_s) for s in twig.segments if s.contact],
                    mcap_bag.contacts_s)

    options = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")
    trunk = analyze(read_bag(stereo_f32_bag.path, options))
    assert (trunk.label, trunk.embodiment) == ("trunk", "robot")
    _assert_matches([(s.start_s, s.end_s) for s in trunk.segments if s.contact],
                    stereo_f32_bag.contacts_s)


def test_bag_named_ambient_has_no_contact(class_bags: dict[str, BagTruth],
                                          tmp_path: Path) -> None:
    ambient = tmp_path / "orchard_ambient1.bag"
    shutil.copy(class_bags["trunk"].path, ambient)  # loud contacts, but labelled ambient

    analysis = analyze(read_bag(ambient))
    assert analysis.label == "ambient"
    assert analysis.segments and not any(s.contact for s in analysis.segments)

    doc = _segment_json(ambient)
    assert doc["label"] == "ambient"
    assert _contacts(doc["segments"]) == []
    assert {s["label"] for s in doc["segments"]} == {"ambient"}


def test_pure_noise_has_no_contact_and_a_warning(tmp_path: Path) -> None:
    truth = write_bag(tmp_path / "noise_leaf1.bag",
                      BagSpec(label="leaf", contacts=(), duration_s=5.0, **SMALL))
    analysis = analyze(read_bag(truth.path))
    assert analysis.segmentation is not None and not analysis.segmentation.contrast_ok
    assert not any(s.contact for s in analysis.segments)
    assert any("contrast" in w and str(truth.path) in w for w in analysis.warnings)

    doc = _segment_json(truth.path)
    assert _contacts(doc["segments"]) == []
    assert doc["thresholds"]["contrast_ok"] is False
    assert any("contrast" in w for w in doc["warnings"])
    # Without --json the warning reaches stderr.
    proc = _cli("segment", truth.path)
    assert proc.returncode == 0 and "contrast" in proc.stderr


def test_contact_running_to_the_end_is_kept(tmp_path: Path) -> None:
    duration = 6.0
    truth = write_bag(tmp_path / "end_twig1.bag",
                      BagSpec(label="twig", contacts=((1.0, 2.5), (3.5, duration)),
                              duration_s=duration, **SMALL))
    for found in (
        [(s.start_s, s.end_s) for s in analyze(read_bag(truth.path)).segments if s.contact],
        _contacts(_segment_json(truth.path)["segments"]),
    ):
        assert len(found) == 2
        _assert_matches(found[:1], truth.contacts_s[:1])
        (start, end), (p_start, p_end) = found[1], truth.contacts_s[1]
        assert abs(start - p_start) <= TOLERANCE_S
        # The audio ends with the last message's samples, about at the planted end.
        assert end >= p_end - TOLERANCE_S


def test_presets_and_overrides(class_bags: dict[str, BagTruth]) -> None:
    bag = class_bags["leaf"].path
    tree = _segment_json(bag, "--preset", "tree_classifier")
    assert tree["params"] == PRESETS["tree_classifier"].to_dict()
    assert tree["preset"] == "tree_classifier"
    assert tree["params"] != PRESETS["paper"].to_dict()

    custom = _segment_json(bag, "--preset", "tree_classifier", "--alpha-offset", "0.3",
                           "--min-contrast", "2")
    expected = PRESETS["tree_classifier"].replace(alpha_offset=0.3, min_contrast=2.0).to_dict()
    assert custom["params"] == expected
    assert custom["preset"] == "tree_classifier+custom"
    assert custom["thresholds"]["t_contact"] > tree["thresholds"]["t_contact"]

    # A minimum duration longer than both contacts (2 s and 1.5 s) leaves none: it is used.
    long_min = _segment_json(bag, "--delta-min", "2.5")
    assert long_min["params"]["delta_min_s"] == 2.5
    assert _contacts(long_min["segments"]) == []

    # The same through analyze().
    settings = AnalysisSettings(params=PRESETS["paper"].replace(delta_min_s=2.5))
    assert not any(s.contact for s in analyze(read_bag(bag), settings).segments)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--alpha-offset", "1.5"], "alpha_offset=1.5 is out of range: must be in [0, 1]"),
        (["--beta-factor", "0"], "beta_factor=0.0 is out of range: must be in (0, 1]"),
        (["--min-contrast", "0.5"], "min_contrast=0.5 is out of range: must be >= 1"),
        (["--delta-min", "-1"], "delta_min_s=-1.0 is out of range: must be >= 0 seconds"),
        (["--preset", "nope"], "unknown preset 'nope'; known: paper, tree_classifier"),
    ],
)
def test_out_of_range_parameters_are_refused(flags: list[str], message: str,
                                             ros1_bag: BagTruth) -> None:
    proc = _cli("segment", "--json", ros1_bag.path, *flags)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("contact-viewer: error: ") and message in lines[0]


def test_help_names_the_three_denoise_modes() -> None:
    proc = _cli("segment", "--help")
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert "--denoise {reference,adaptive,off}" in text
    assert "reference: stationary spectral gating against the noise reference's spectrum" in text
    assert "adaptive: noisereduce non-stationary gating" in text and "no reference" in text


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--denoise", "reference"], "--denoise reference: no noise reference for this probe bag"),
        (["--no-denoise", "--denoise", "adaptive"], "--no-denoise contradicts --denoise adaptive"),
    ],
)
def test_impossible_denoise_requests_are_one_line_errors(flags: list[str], message: str,
                                                         ros1_bag: BagTruth) -> None:
    proc = _cli("segment", "--json", ros1_bag.path, *flags)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("contact-viewer: error: ") and message in lines[0]


def test_config_references_are_chosen_by_embodiment_and_each_one_matters(
        tmp_path: Path, ros1_bag: BagTruth, stereo_f32_bag: BagTruth) -> None:
    from contact_viewer.cli import build_parser
    from contact_viewer.cli.common import analysis_settings, load_app_config
    from contact_viewer.session.label_file import reading_of
    from contact_viewer.synthetic.demo import write_noise_references
    from contact_viewer.viewer.info import info_markdown

    probe_ref, robot_ref = write_noise_references(tmp_path / "refs")
    config = tmp_path / "lab.toml"
    config.write_text('[denoise]\nprobe = "refs/humming.wav"\nrobot = "refs/robo_humming.wav"\n')
    parser = build_parser()

    def settings(bag: Path, *flags: str) -> AnalysisSettings:
        args = parser.parse_args(["segment", str(bag), "--config", str(config), *flags])
        return analysis_settings(args, load_app_config(args), bag)

    robot_bag = stereo_f32_bag.path  # robot_trunk1.bag
    assert (settings(ros1_bag.path).noise_ref, settings(robot_bag).noise_ref) == (
        probe_ref.resolve(), robot_ref.resolve())
    assert settings(robot_bag).denoise == "reference"
    assert settings(robot_bag, "--noise-ref", str(probe_ref)).noise_ref == probe_ref
    assert settings(robot_bag, "--denoise", "adaptive").denoise == "adaptive"
    assert settings(robot_bag, "--no-denoise").denoise == "off"
    assert settings(robot_bag, "--no-denoise").noise_ref is None

    # The label file's reading names the reference by name and content (BLAKE2b-128).
    options = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")
    data = read_bag(robot_bag, options)
    reading = reading_of(data, settings(robot_bag))
    assert reading is not None and reading.denoise == "reference"
    assert reading.noise_ref == {
        "name": "robo_humming.wav",
        "blake2b": hashlib.blake2b(robot_ref.read_bytes(), digest_size=16).hexdigest()}
    adaptive_reading = reading_of(data, settings(robot_bag, "--denoise", "adaptive"))
    assert adaptive_reading is not None and adaptive_reading.noise_ref is None

    # The robot bag gated against its own reference and against the probe's: different.
    own = analyze(data, settings(robot_bag))
    other = analyze(data, settings(robot_bag, "--noise-ref", str(probe_ref)))
    assert own.denoised is not None and other.denoised is not None
    assert not np.allclose(own.denoised, other.denoised, atol=1e-4)
    # The robot's own reference removes more of its noise between the contacts.
    quiet = slice(0, int(1.5 * 44100))
    assert np.std(own.denoised[quiet]) < np.std(other.denoised[quiet])
    _assert_matches([(s.start_s, s.end_s) for s in own.segments if s.contact],
                    stereo_f32_bag.contacts_s)
    assert "| denoise | reference (robo_humming.wav) |" in info_markdown(data, own, own.segments)
    adaptive = analyze(data, settings(robot_bag, "--denoise", "adaptive"))
    assert adaptive.denoise == "adaptive" and adaptive.denoised is not None
    assert "| denoise | adaptive (no reference) |" in info_markdown(data, adaptive,
                                                                    adaptive.segments)

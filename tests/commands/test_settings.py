"""``commands.settings``: a command's analysis choice resolved per bag (noise reference by
embodiment), from a real config file."""

from __future__ import annotations

from pathlib import Path

import pytest

from contact_viewer.commands.settings import AnalysisChoice, BagSettings
from contact_viewer.config import load_config
from contact_viewer.errors import ConfigError


@pytest.fixture
def config_file(tmp_path: Path) -> Path:
    (tmp_path / "refs").mkdir()
    for name in ("hum.wav", "robo.wav"):
        (tmp_path / "refs" / name).write_bytes(b"")  # only named here, never read
    path = tmp_path / "lab.toml"
    path.write_text('[audio]\nrate = 44100\nchannels = 2\nformat = "F32LE"\n'
                    '[segmentation]\npreset = "tree_classifier"\n'
                    '[denoise]\nprobe = "refs/hum.wav"\nrobot = "refs/robo.wav"\n')
    return path


def test_each_bag_gets_its_embodiments_reference(config_file: Path) -> None:
    settings = BagSettings.from_config(load_config(config_file), labels_dir=Path("labels"))
    assert (settings.read.audio_rate, settings.read.audio_channels) == (44100, 2)
    probe = settings.session_for(Path("x/probe_leaf1.bag"), label_policy="fallback")
    robot = settings.analysis_for(Path("x/robot_trunk1.bag"))
    refs = config_file.parent / "refs"
    assert probe.analysis.noise_ref == (refs / "hum.wav").resolve()
    assert robot.noise_ref == (refs / "robo.wav").resolve()
    assert probe.analysis.denoise == "reference" and probe.label_policy == "fallback"
    assert probe.labels_dir == Path("labels") and probe.analysis.preset == "tree_classifier"


def test_command_line_on_top_of_the_config(config_file: Path, tmp_path: Path) -> None:
    config = load_config(config_file)
    one = AnalysisChoice.from_config(config, noise_ref=tmp_path / "mine.wav",
                                     changes={"alpha_offset": 0.3}, label="twig")
    bag = one.for_bag(Path("robot_trunk1.bag"))
    assert bag.noise_ref == tmp_path / "mine.wav" and bag.label == "twig"
    assert bag.params.alpha_offset == 0.3 and bag.preset == "tree_classifier+custom"
    assert bag.params.beta_factor == 0.1, "the rest of the config's preset is kept"
    off = AnalysisChoice.from_config(config, no_denoise=True).for_bag(Path("robot_trunk1.bag"))
    assert (off.denoise, off.noise_ref) == ("off", None)
    with pytest.raises(ConfigError, match="--no-denoise contradicts --denoise adaptive"):
        AnalysisChoice.from_config(config, no_denoise=True, denoise="adaptive")


def test_a_reference_mode_without_a_reference_names_the_bag() -> None:
    choice = AnalysisChoice(denoise="reference")
    with pytest.raises(ConfigError, match="no noise reference for this probe bag") as err:
        choice.for_bag(Path("data/probe_leaf1.bag"))
    assert err.value.path == Path("data/probe_leaf1.bag")

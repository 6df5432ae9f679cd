"""The TOML config file: what it sets, and clear errors naming the file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from contact_viewer.config import AppConfig, load_config
from contact_viewer.errors import ConfigError
from contact_viewer.segments.params import PRESETS
from contact_viewer.streams.options import ReadOptions
from contact_viewer.synthetic import BagTruth

CLI = str(Path(sys.executable).with_name("contact-viewer"))

FULL = """
[topics]
audio = "/mic/audio"
image = "/camera1/color/image_raw"
wrench = "/ft_sensor"

[audio]          # used only when the bag has no AudioInfo
rate = 44100
channels = 2
format = "F32LE"
clock = "header"

[segmentation]
preset = "tree_classifier"
alpha_offset = 0.2
delta_min_s = 0.5

[denoise]
probe = "noise/humming.wav"
robot = "/abs/robo_humming.wav"
"""


def _write(tmp_path: Path, text: str, name: str = "contact-viewer.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_full_config(tmp_path: Path) -> None:
    path = _write(tmp_path, FULL)
    config = load_config(path)

    assert config.source == path
    topics = config.read.topics
    assert (topics.audio, topics.image, topics.wrench) == (
        "/mic/audio", "/camera1/color/image_raw", "/ft_sensor")
    assert (config.read.audio_rate, config.read.audio_channels, config.read.audio_format) == (
        44100, 2, "F32LE")
    assert config.read.clock == "header"
    assert config.preset == "tree_classifier"
    assert config.params == PRESETS["tree_classifier"].replace(alpha_offset=0.2, delta_min_s=0.5)
    assert config.noise_refs == {"probe": (tmp_path / "noise/humming.wav").resolve(),
                                 "robot": Path("/abs/robo_humming.wav")}


def test_no_config_and_empty_config_are_the_defaults(tmp_path: Path) -> None:
    assert load_config(None) == AppConfig()
    empty = load_config(_write(tmp_path, "# nothing\n"))
    assert empty.read == ReadOptions() and empty.params == PRESETS["paper"]
    assert empty.preset == "paper" and empty.noise_refs == {}


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("[audio\nrate = 1\n", "not valid TOML"),
        ("[audio]\nrate = \n", "not valid TOML"),
        ("[viewer]\nfps = 3\n", "unknown section(s) viewer; known: audio, augment, denoise, "
                                "model, segmentation, topics"),
        ("[augment]\ncopy = 2\n", "unknown key(s) copy in [augment]"),
        ("[augment]\ncopies = 2.5\n", "[augment] copies = 2.5 must be an integer"),
        ("[augment]\nnoise_snr_db = 20\n", "[augment] noise_snr_db = 20 must be a list of numbers"),
        ("[augment.noise]\nprobe = 3\n", "[augment.noise] probe = 3 must be a path or a list"),
        ("[segmentation]\nalpha_offset = 2.0\n", "[segmentation] alpha_offset=2.0 is out of range"),
        ("[segmentation]\nalpha = 0.2\n", "unknown segmentation parameter(s) alpha"),
        ("[segmentation]\npreset = \"fast\"\n", "unknown preset 'fast'"),
        ("[audio]\nsample_rate = 16000\n", "unknown key(s) sample_rate in [audio]"),
        ("[audio]\nrate = \"fast\"\n", "[audio] rate = 'fast' must be an integer"),
        ("[audio]\nrate = 0\n", "[audio] audio_rate=0 is out of range: must be an integer "
         "from 1000 to 768000 (Hz, what a sound card records)"),
        ("[audio]\nforce_reading = 1\n", "[audio] force_reading = 1 must be true or false"),
        ("[audio]\nchannels = -2\n", "[audio] audio_channels=-2 is out of range"),
        ("[audio]\nclock = \"gps\"\n",
         "[audio] clock='gps' is out of range: must be one of 'receive', 'header'"),
        ("[audio]\nformat = \"mulaw\"\n", "[audio] audio_format='mulaw' is out of range"),
        ("[denoise]\nmode = \"loud\"\n", "[denoise] mode='loud' is out of range"),
        ("[topics]\naudio = 3\n", "[topics] audio = 3 must be a string"),
        ("topics = 3\n", "[topics] must be a table"),
    ],
)
def test_bad_config_raises_config_error_naming_the_file(text: str, problem: str,
                                                        tmp_path: Path) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert err.value.path == path
    assert str(path) in str(err.value)
    assert problem in err.value.message
    assert err.value.exit_code == 2


def test_binary_and_missing_files(tmp_path: Path) -> None:
    binary = tmp_path / "cfg.toml"
    binary.write_bytes(b"\xff\xfe\x00junk")
    with pytest.raises(ConfigError, match="not valid TOML") as err:
        load_config(binary)
    assert err.value.path == binary
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")


def _info(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, "info", "--json", *map(str, args)], capture_output=True,
                          text=True, timeout=120)


def test_config_audio_format_used_for_a_bag_without_audio_info(stereo_f32_bag: BagTruth,
                                                               tmp_path: Path) -> None:
    cfg = _write(tmp_path, '[audio]\nrate = 44100\nchannels = 2\nformat = "F32LE"\n')
    proc = _info(stereo_f32_bag.path, "--config", cfg)
    assert proc.returncode == 0, proc.stderr
    audio = json.loads(proc.stdout)["audio"]
    assert (audio["sample_rate"], audio["channels"], audio["format"]) == (44100, 2, "F32LE")
    assert audio["samples"] == stereo_f32_bag.n_audio_samples

    # A command-line option overrides the file (a reading this far off must be forced).
    proc = _info(stereo_f32_bag.path, "--config", cfg, "--audio-rate", "22050")
    assert proc.returncode == 2 and "--force-reading" in proc.stderr, proc.stderr
    proc = _info(stereo_f32_bag.path, "--config", cfg, "--audio-rate", "22050",
                 "--force-reading")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["audio"]["sample_rate"] == 22050


def test_config_auto_format_and_force_reading(stereo_f32_bag: BagTruth, tmp_path: Path) -> None:
    """``format = "auto"`` finds the reading (and says so); ``force_reading = true`` reads a
    misfit one, as ``--force-reading`` does."""
    proc = _info(stereo_f32_bag.path, "--config", _write(tmp_path, '[audio]\nformat = "auto"\n'))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    audio = summary["audio"]
    assert (audio["sample_rate"], audio["channels"], audio["format"]) == (44100, 2, "F32LE")
    assert any("auto read it as --audio-format F32LE --audio-rate 44100 --audio-channels 2"
               in w for w in summary["warnings"]), summary["warnings"]

    forced = tmp_path / "forced"
    forced.mkdir()
    cfg = _write(forced, "[audio]\nrate = 8000\nforce_reading = true\n")
    proc = _info(stereo_f32_bag.path, "--config", cfg)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["audio"]["sample_rate"] == 8000
    assert load_config(cfg).read.force_reading is True


def test_cli_bad_config_is_one_line(ros1_bag: BagTruth, tmp_path: Path) -> None:
    cfg = _write(tmp_path, "[audio\n")
    proc = _info(ros1_bag.path, "--config", cfg)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert str(cfg) in line and "not valid TOML" in line


def test_config_topic_not_in_bag(ros1_bag: BagTruth, tmp_path: Path) -> None:
    cfg = _write(tmp_path, '[topics]\naudio = "/mic/audio"\n')
    proc = _info(ros1_bag.path, "--config", cfg)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "/mic/audio is not in the bag" in line and "/audio" in line


def test_augment_section_ranges_noise_per_embodiment_and_range_errors(tmp_path: Path) -> None:
    from contact_viewer.commands.train import augment_settings
    from contact_viewer.model.augment import AugmentSettings

    path = tmp_path / "lab.toml"
    path.write_text('[augment]\nenabled = true\ncopies = 3\nnoise_snr_db = [25, 15]\n'
                    'motor_gain_db = [-3, 0]\n[augment.noise]\nprobe = ["wavs/robo.wav", '
                    '"wavs/arm.wav"]\nrobot = "wavs/robo.wav"\n')
    config = load_config(path)
    assert config.augment_enabled
    assert config.augment_noise == {
        "probe": ((tmp_path / "wavs/robo.wav").resolve(), (tmp_path / "wavs/arm.wav").resolve()),
        "robot": ((tmp_path / "wavs/robo.wav").resolve(),)}
    settings = augment_settings(config)
    assert settings == AugmentSettings(copies=3, noise_snr_db=(25.0, 15.0),
                                       motor_gain_db=(-3.0, 0.0))
    assert augment_settings(load_config(None)) is None, "off unless asked"
    assert augment_settings(load_config(None), copies=4, enabled=True) == AugmentSettings(copies=4)
    path.write_text("[augment]\nstretch = 0.7\n")
    with pytest.raises(ConfigError, match=r"\[augment\] stretch=0\.7 is out of range") as err:
        augment_settings(load_config(path), enabled=True)
    assert str(path) in str(err.value)

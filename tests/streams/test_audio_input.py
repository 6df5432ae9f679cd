"""Every recorder family read end to end: format, clock convention, contacts, click/flash.

The bags are written with the packages' own message definitions (tests/support/
recorder_bags.py), ROS 1 and ROS 2 (mcap), with the recorders' stamping. The click and the
white frame are found from the decoded samples and pixels, not from the writer's truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from recorder_bags import AUDIO_T0_NS, LATENCY_NS, RecorderBag, write_recorder_bag

from contact_viewer.bag.roles import TopicOverrides
from contact_viewer.errors import ConfigError, StreamError
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import BagData, ImageFrame

FRAME_MS = 1e3 / 30
RECORDERS = ("sounddevice_ros", "foxglove_raw_audio", "naoqi")
GENERIC = ReadOptions(topics=TopicOverrides(audio="/audio"), audio_rate=44100,
                      audio_channels=2)


def _bag(tmp_path: Path, recorder: str, ros_version: int, **kw: object) -> RecorderBag:
    name = f"{recorder}_twig1" + (".bag" if ros_version == 1 else "")
    return write_recorder_bag(tmp_path / name, recorder, ros_version=ros_version, **kw)  # type: ignore[arg-type]


def _read(bag: RecorderBag, options: ReadOptions | None = None) -> tuple[BagData, int]:
    """(data, |click - flash| in ns), both found from what was decoded."""
    frames: list[ImageFrame] = []
    data = read_bag(bag.path, options, frame_sink=frames.append)
    assert data.audio is not None
    click = int(data.audio.times_ns()[int(np.argmax(np.abs(data.audio.mono)))])
    flash = max(frames, key=lambda f: float(np.asarray(f.pixels).mean())).t_ns
    assert flash == bag.flash_ns
    return data, abs(click - flash)


def _assert_contacts(data: BagData, bag: RecorderBag) -> None:
    found = [(s.start_s, s.end_s) for s in analyze(data, AnalysisSettings()).segments
             if s.contact]
    assert len(found) == len(bag.contacts_s), found
    for (s, e), (ps, pe) in zip(found, bag.contacts_s, strict=True):
        assert abs(s - ps) <= 0.1 and abs(e - pe) <= 0.1


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("recorder", RECORDERS)
def test_each_recorder_reads_without_options(tmp_path: Path, recorder: str,
                                             ros_version: int) -> None:
    bag = _bag(tmp_path, recorder, ros_version)
    data, pairing_ns = _read(bag)
    audio = data.audio
    assert audio is not None and data.roles is not None
    assert (audio.sample_rate, audio.channels, audio.recorder) == (44100, 2, recorder)
    assert data.roles.recorder == recorder and data.roles.audio == "/audio"
    assert audio.format == ("F32LE" if recorder == "sounddevice_ros" else "S16LE")
    assert (audio.time_source, audio.stamp) == ("receive", "end")
    assert data.roles.audio_info == ("/audio_info" if recorder == "sounddevice_ros" else None)
    # Receive times mark the block's end: sample 0 sits one block before the first, plus
    # the latency.
    assert abs(audio.t0_ns - AUDIO_T0_NS - LATENCY_NS) < 1_000
    assert pairing_ns < FRAME_MS * 1e6
    assert not [w for w in data.warnings if "AudioInfo" in w or "lasts" in w], data.warnings
    _assert_contacts(data, bag)


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize(("recorder", "marks"), [("sounddevice_ros", "end"),
                                                 ("foxglove_raw_audio", "start"),
                                                 ("naoqi", "end")])
def test_header_clock_takes_each_recorders_convention(tmp_path: Path, recorder: str,
                                                      marks: str, ros_version: int) -> None:
    bag = _bag(tmp_path, recorder, ros_version, duration_s=4.0, contacts_s=((1.0, 2.0),))
    data, pairing_ns = _read(bag, ReadOptions(clock="header"))
    assert data.audio is not None
    assert (data.audio.time_source, data.audio.stamp) == ("header", marks)
    # A stamp of the first sample has no latency in it; a publish-time stamp has.
    latency = 0 if marks == "start" else LATENCY_NS
    assert abs(data.audio.t0_ns - AUDIO_T0_NS - latency) < 1_000
    assert pairing_ns < FRAME_MS * 1e6


def test_a_sounddevice_rate_change_is_refused(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "sounddevice_ros", 1, rate_change_block=100)
    with pytest.raises(StreamError, match="/audio_info") as err:
        read_bag(bag.path)
    assert "44100 Hz 2 ch F32LE -> 48000 Hz 2 ch F32LE" in err.value.message
    assert "/audio " in err.value.message


def test_a_foxglove_rate_change_is_refused(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "foxglove_raw_audio", 2, rate_change_block=50)
    with pytest.raises(StreamError, match="/audio message 51"):
        read_bag(bag.path)


def test_a_foxglove_format_the_schema_does_not_name_is_refused(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "foxglove_raw_audio", 1, foxglove_format="opus")
    with pytest.raises(StreamError, match=r"'opus'.*only 'pcm-s16'"):
        read_bag(bag.path)


@pytest.mark.parametrize("ros_version", [1, 2])
def test_a_generic_array_is_named_then_read_with_audio_topic(tmp_path: Path,
                                                             ros_version: int) -> None:
    bag = _bag(tmp_path, "generic", ros_version)
    plain = read_bag(bag.path)
    assert plain.audio is None and plain.roles is not None and plain.roles.audio is None
    assert any("--audio-topic" in w and "/audio: lab_msgs/msg/MicBlock (int16[] samples)" in w
               for w in plain.warnings), plain.warnings

    data, pairing_ns = _read(bag, GENERIC)
    assert data.audio is not None
    assert (data.audio.recorder, data.audio.format, data.audio.sample_rate,
            data.audio.channels) == ("generic", "S16LE", 44100, 2)
    (note,) = [w for w in data.warnings if "generic audio" in w]
    assert "(int16[] samples) as S16LE" in note and "44100 Hz, 2 ch" in note
    assert pairing_ns < FRAME_MS * 1e6
    _assert_contacts(data, bag)

    # Its stamps mark the first sample (taken so under --clock header, and said).
    header, pairing_ns = _read(bag, ReadOptions(topics=GENERIC.topics, audio_rate=44100,
                                                audio_channels=2, clock="header"))
    assert header.audio is not None and header.audio.stamp == "start"
    assert any("first sample under --clock header" in w for w in header.warnings)
    assert pairing_ns < FRAME_MS * 1e6


def test_generic_without_rate_says_what_it_assumed(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "generic", 1, sample_rate=22050, channels=1)
    data = read_bag(bag.path, ReadOptions(topics=TopicOverrides(audio="/audio")))
    assert data.audio is not None and data.audio.sample_rate == 22050
    assert any("22050 Hz, 1 ch assumed" in w for w in data.warnings)


def test_audio_topic_naming_no_audio_is_refused(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "sounddevice_ros", 1, duration_s=1.0, contacts_s=())
    with pytest.raises(ConfigError, match=r"/audio_info .*holds no audio"):
        read_bag(bag.path, ReadOptions(topics=TopicOverrides(audio="/audio_info")))


def test_several_candidates_the_choice_is_named(tmp_path: Path) -> None:
    bag = _bag(tmp_path, "naoqi", 1, duration_s=2.0, contacts_s=(), flash_s=1.0,
               topic="/mic", extra_audio_topic="/naoqi_driver/audio")
    data = read_bag(bag.path)
    assert data.roles is not None and data.roles.audio == "/mic"
    assert any(w.startswith("audio: chose /mic of /mic, /naoqi_driver/audio") for w in
               data.warnings)
    other = read_bag(bag.path, ReadOptions(topics=TopicOverrides(audio="/naoqi_driver/audio")))
    assert other.roles is not None and other.roles.audio == "/naoqi_driver/audio"
    assert other.audio is not None and other.audio.recorder == "naoqi"

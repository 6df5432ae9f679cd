"""Every recorder family read end to end: format, clock convention, contacts, click/flash.

The bags come from the synthetic writer as each recorder writes them (the packages' own
message definitions, the recorders' block sizes and stamping), ROS 1 and ROS 2 (mcap); what
it does not write (a rate change mid-bag, another format, a second audio topic) is made by
editing its bags (tests/support/bag_edit.py). The contacts, the click and the white frame
are found from the decoded samples and pixels, then compared with what was planted.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bag_edit import edit_bag

from contact_viewer.bag.msgdefs import AUDIO_INFO, AUDIO_MSGDEFS, typestore_with_audio
from contact_viewer.bag.roles import TopicOverrides
from contact_viewer.errors import ConfigError, StreamError
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import BagData, ImageFrame
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S

MakeBag = Callable[..., BagTruth]
FRAME_NS = NS_PER_S / 30
LATENCY_NS = 3_000_000
MONOTONIC_OFFSET_NS = 1_700_000_000 * NS_PER_S - 12_345 * NS_PER_S  # stamps: s since boot
RECORDERS = ("sounddevice_ros", "foxglove_raw_audio", "naoqi")
#: What a header stamp marks, per recorder (a receive time marks the block's end for all).
HEADER_MARKS = {"sounddevice_ros": "end", "foxglove_raw_audio": "start", "naoqi": "end",
                "generic": "start"}
BAG: dict[str, Any] = {"label": "twig", "duration_s": 6.0, "contacts": ((1.5, 2.5), (4.0, 5.0)),
                       "flashes_s": (3.2,), "audio_latency_ns": LATENCY_NS, "width": 32,
                       "height": 24}


def _generic(truth: BagTruth, **kw: Any) -> ReadOptions:
    return ReadOptions(topics=TopicOverrides(audio=truth.audio_topic),
                       audio_rate=truth.sample_rate, audio_channels=truth.channels, **kw)


def _read(truth: BagTruth, options: ReadOptions | None = None) -> BagData:
    """The bag read; asserts the planted contacts are found and the click (the loudest
    sample outside the contacts found) pairs with the white frame within a frame."""
    frames: list[ImageFrame] = []
    data = read_bag(truth.path, options, frame_sink=frames.append)
    audio = data.audio
    assert audio is not None
    found = [(s.start_s, s.end_s) for s in analyze(data, AnalysisSettings()).segments
             if s.contact]
    assert len(found) == len(truth.contacts_s), found
    for (s, e), (ps, pe) in zip(found, truth.contacts_s, strict=True):
        assert abs(s - ps) <= 0.1 and abs(e - pe) <= 0.1
    level = np.abs(audio.mono)
    seconds = (audio.times_ns() - data.start_ns) / NS_PER_S
    for s, e in found:
        level[(seconds >= s - 0.05) & (seconds <= e + 0.05)] = 0.0
    click = int(audio.times_ns()[int(np.argmax(level))])
    flash = max(frames, key=lambda f: float(np.asarray(f.pixels).mean()))
    assert flash.t_ns == truth.image_times_ns[truth.flash_frames[0]]
    assert abs(click - flash.t_ns) < FRAME_NS
    return data


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("recorder", RECORDERS)
def test_each_recorder_reads_without_options(make_bag: MakeBag, recorder: str,
                                             ros_version: int) -> None:
    truth = make_bag(recorder=recorder, ros_version=ros_version, **BAG)
    data = _read(truth)
    audio = data.audio
    assert audio is not None and data.roles is not None
    assert (audio.sample_rate, audio.channels, audio.recorder) == (
        truth.sample_rate, truth.channels, recorder)
    assert data.roles.recorder == recorder and data.roles.audio == truth.audio_topic
    assert data.roles.audio_info == truth.audio_info_topic
    assert audio.format == truth.audio_format
    assert (audio.time_source, audio.stamp) == ("receive", "end")
    # Receive times mark the block's end: sample 0 one block before the first; the latency
    # is what is left.
    assert audio.t0_ns - truth.audio_t0_ns == LATENCY_NS
    assert not [w for w in data.warnings if "AudioInfo" in w or "lasts" in w], data.warnings


@pytest.mark.parametrize("ros_version", [1, 2])
@pytest.mark.parametrize("recorder", [*RECORDERS, "generic"])
def test_header_clock_takes_each_recorders_convention(make_bag: MakeBag, recorder: str,
                                                      ros_version: int) -> None:
    truth = make_bag(recorder=recorder, ros_version=ros_version, **BAG)
    generic = recorder == "generic"
    data = _read(truth, _generic(truth, clock="header") if generic else ReadOptions(
        clock="header"))
    assert data.audio is not None
    marks = HEADER_MARKS[recorder]
    assert (data.audio.time_source, data.audio.stamp) == ("header", marks)
    # A stamp of the first sample has no latency in it; a publish-time stamp has it.
    assert data.audio.t0_ns - truth.audio_t0_ns == (0 if marks == "start" else LATENCY_NS)
    assert not [w for w in data.warnings if "not on the bag's clock" in w]
    if generic:
        assert any("first sample under --clock header" in w for w in data.warnings)


@pytest.mark.parametrize("recorder", [*RECORDERS, "generic"])
def test_stamps_on_another_clock_fall_back_to_the_receive_times(make_bag: MakeBag,
                                                                recorder: str) -> None:
    truth = make_bag(recorder=recorder, ros_version=2,
                     audio_header_offset_ns=MONOTONIC_OFFSET_NS, **BAG)
    data = _read(truth, _generic(truth, clock="header") if recorder == "generic" else
                 ReadOptions(clock="header"))
    assert data.audio is not None
    assert (data.audio.time_source, data.audio.stamp) == ("receive", "end")
    assert data.audio.t0_ns - truth.audio_t0_ns == LATENCY_NS
    (note,) = [w for w in data.warnings if "not on the bag's clock" in w]
    assert note.startswith(f"audio {truth.audio_topic}:")


def _at_48k(after: int, topic: str) -> Callable[[str, int, Any], list[tuple[str, Any]]]:
    def edit(name: str, k: int, msg: Any) -> list[tuple[str, Any]]:
        if name == topic and k >= after:
            msg = dataclasses.replace(msg, sample_rate=48000)
        return [(name, msg)]
    return edit


def test_a_sounddevice_rate_change_is_refused(make_bag: MakeBag, tmp_path: Path) -> None:
    truth = make_bag(recorder="sounddevice_ros", **BAG)
    bag = edit_bag(truth.path, tmp_path / "changed.bag", _at_48k(100, "/audio_info"))
    with pytest.raises(StreamError, match="/audio_info") as err:
        read_bag(bag)
    assert "44100 Hz 2 ch F32LE -> 48000 Hz 2 ch F32LE" in err.value.message
    assert err.value.message.startswith("audio on /audio changes format at 2.3")


def test_a_foxglove_rate_change_is_refused(make_bag: MakeBag, tmp_path: Path) -> None:
    truth = make_bag(recorder="foxglove_raw_audio", ros_version=2, **BAG)
    bag = edit_bag(truth.path, tmp_path / "changed", _at_48k(50, "/audio"))
    with pytest.raises(StreamError, match="/audio message 51"):
        read_bag(bag)


def test_a_foxglove_format_the_schema_does_not_name_is_refused(make_bag: MakeBag,
                                                              tmp_path: Path) -> None:
    truth = make_bag(recorder="foxglove_raw_audio", **BAG)
    bag = edit_bag(truth.path, tmp_path / "opus.bag", lambda name, k, msg: [
        (name, dataclasses.replace(msg, format="opus") if name == "/audio" else msg)])
    with pytest.raises(StreamError, match=r"'opus'.*only 'pcm-s16'"):
        read_bag(bag)


@pytest.mark.parametrize("ros_version", [1, 2])
def test_a_generic_array_is_named_then_read_with_audio_topic(make_bag: MakeBag,
                                                             ros_version: int) -> None:
    truth = make_bag(recorder="generic", ros_version=ros_version, sample_rate=44100,
                     channels=2, **BAG)
    plain = read_bag(truth.path)
    assert plain.audio is None and plain.roles is not None and plain.roles.audio is None
    assert any("--audio-topic" in w and
               "/contact_mic/block: mic_lab_msgs/msg/MicBlock (int16[] samples)" in w
               for w in plain.warnings), plain.warnings

    data = _read(truth, _generic(truth))
    assert data.audio is not None
    assert (data.audio.recorder, data.audio.format, data.audio.sample_rate,
            data.audio.channels) == ("generic", "S16LE", 44100, 2)
    (note,) = [w for w in data.warnings if "generic audio" in w]
    assert "(int16[] samples) as S16LE" in note and "44100 Hz, 2 ch" in note


def test_generic_takes_rate_and_channels_from_an_info_topic(make_bag: MakeBag,
                                                           tmp_path: Path) -> None:
    truth = make_bag(recorder="generic", ros_version=2, sample_rate=44100, channels=2, **BAG)
    info = typestore_with_audio(2).types[AUDIO_INFO](
        channels=2, sample_rate=44100, sample_format="S16LE", bitrate=0, coding_format="wave")
    bag = edit_bag(truth.path, tmp_path / "with_info", lambda name, k, msg: (
        [("/contact_mic/info", info, AUDIO_INFO)] if name == truth.audio_topic and k == 0
        else []) + [(name, msg)], types=AUDIO_MSGDEFS)
    data = read_bag(bag, ReadOptions(topics=TopicOverrides(audio=truth.audio_topic)))
    assert data.roles is not None and data.roles.audio_info == "/contact_mic/info"
    assert data.audio is not None
    assert (data.audio.sample_rate, data.audio.channels) == (44100, 2)
    (note,) = [w for w in data.warnings if "generic audio" in w]
    assert note.endswith("rate and channels from the info topic /contact_mic/info")
    assert not [w for w in data.warnings if "assum" in w or "lasts" in w], data.warnings


def test_generic_without_rate_says_what_it_assumed(make_bag: MakeBag) -> None:
    truth = make_bag(recorder="generic", **BAG)  # 22050 Hz mono, as the default assumes
    data = _read(truth, ReadOptions(topics=TopicOverrides(audio=truth.audio_topic)))
    assert data.audio is not None and data.audio.sample_rate == 22050
    assert any("22050 Hz, 1 ch assumed" in w for w in data.warnings)


def test_audio_topic_naming_no_audio_is_refused(make_bag: MakeBag) -> None:
    truth = make_bag(recorder="sounddevice_ros", duration_s=1.0, contacts=())
    with pytest.raises(ConfigError, match=r"/audio_info .*holds no audio"):
        read_bag(truth.path, ReadOptions(topics=TopicOverrides(audio="/audio_info")))


def test_several_candidates_the_choice_is_named(make_bag: MakeBag, tmp_path: Path) -> None:
    truth = make_bag(recorder="naoqi", **BAG)
    bag = edit_bag(truth.path, tmp_path / "two.bag", lambda name, k, msg: [(name, msg)] + (
        [("/mic", msg)] if name == truth.audio_topic else []))
    data = read_bag(bag)
    assert data.roles is not None and data.roles.audio == "/mic"
    assert "audio: chose /mic of /mic, /naoqi_driver/audio (use --audio-topic to pick " \
           "another)" in data.warnings
    other = read_bag(bag, ReadOptions(topics=TopicOverrides(audio=truth.audio_topic)))
    assert other.roles is not None and other.roles.audio == truth.audio_topic
    assert other.audio is not None and other.audio.recorder == "naoqi"

"""The audio clock on bags written the way real recorders write them.

A recorder publishes an audio message when its buffer is full, so the receive time marks the
buffer's end; ``audio_capture`` stamps ``AudioDataStamped`` with the buffer's first sample on
its pipeline clock (often the monotonic clock). Each bag here holds a flash: a click in the
audio and an all-white camera frame at the same instant. The reader must pair them within
one frame period, found from the decoded samples and pixels, not from the generator's truth.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.config import load_config
from contact_viewer.errors import ConfigError
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import BagData, ImageFrame
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S

MakeBag = Callable[..., BagTruth]
CLI = str(Path(sys.executable).with_name("contact-viewer"))
FPS = 30.0
FLASH_S = 1.5  # 10 ms before camera frame 45 (frames at 10 ms + k / 30 s)
LATENCY_NS = 3_000_000
MONOTONIC_NS = 12_345 * NS_PER_S  # audio_capture's pipeline clock: seconds since boot
#: Like a real recorder: 4096-sample buffers, no AudioInfo, transport latency.
RECORDER: dict[str, Any] = {"samples_per_message": 4096, "audio_info": False,
                            "audio_latency_ns": LATENCY_NS, "flashes_s": (FLASH_S,),
                            "contacts": (), "duration_s": 3.0, "embodiment": "robot",
                            "fps": FPS, "width": 32, "height": 24}
STEREO = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")


def _read(truth: BagTruth, options: ReadOptions | None = None
          ) -> tuple[BagData, list[tuple[int, float]]]:
    """The bag read with frames decoded: (data, [(frame time ns, mean brightness)])."""
    frames: list[ImageFrame] = []
    data = read_bag(truth.path, options, frame_sink=frames.append)
    return data, [(f.t_ns, float(np.asarray(f.pixels, np.float64).mean()))
                  for f in frames if f.pixels is not None]


def _click_ns(data: BagData) -> int:
    """Time of the loudest sample of the decoded audio: the flash's click."""
    assert data.audio is not None
    return int(data.audio.times_ns()[int(np.argmax(np.abs(data.audio.mono)))])


def _flash_ns(frames: list[tuple[int, float]]) -> int:
    """Time of the brightest frame."""
    t, level = max(frames, key=lambda f: f[1])
    assert level > 250 and sorted(v for _, v in frames)[-2] < 200  # one white frame
    return t


def _foreign(data: BagData) -> list[str]:
    return [w for w in data.warnings if "not on the bag's clock" in w]


def _pairing_ms(data: BagData, frames: list[tuple[int, float]]) -> float:
    return abs(_click_ns(data) - _flash_ns(frames)) / 1e6


@pytest.mark.parametrize("ros_version", [1, 2])
def test_receive_times_at_buffer_ends_pair_flash_and_click(ros_version: int,
                                                           make_bag: MakeBag) -> None:
    truth = make_bag(ros_version=ros_version, **RECORDER)
    data, frames = _read(truth)

    assert data.audio is not None and data.audio.stamp == "end"
    assert _pairing_ms(data, frames) < 1e3 / FPS
    # Sample 0 is one 4096-sample buffer (186 ms) before the first receive time; what is
    # left is the transport latency.
    assert data.audio.t0_ns - truth.audio_t0_ns == LATENCY_NS
    # The click found in the samples is the planted one; the flash frame is the planted one.
    assert data.audio.times_ns()[truth.flash_samples[0]] == _click_ns(data)
    assert _flash_ns(frames) == truth.image_times_ns[truth.flash_frames[0]]


def test_audio_first_in_the_bag_starts_before_the_bag(make_bag: MakeBag) -> None:
    """Without AudioInfo or wrench the first audio message is the bag's first message: its
    buffer began 186 ms earlier, so the audio starts before the bag's first message."""
    truth = make_bag(wrench=False, **RECORDER)
    data, frames = _read(truth)
    assert data.start_ns == truth.start_ns
    assert data.audio_offset_s == pytest.approx(
        (truth.audio_t0_ns + LATENCY_NS - truth.start_ns) / NS_PER_S)
    assert data.audio_offset_s < -0.18
    assert _pairing_ms(data, frames) < 1e3 / FPS


def test_stereo_f32_44k_without_audio_info(make_bag: MakeBag) -> None:
    truth = make_bag(sample_rate=44100, channels=2, audio_format="F32LE", **RECORDER)
    data, frames = _read(truth, STEREO)
    assert data.audio is not None
    assert (data.audio.sample_rate, data.audio.channels) == (44100, 2)
    assert data.audio.t0_ns - truth.audio_t0_ns == LATENCY_NS  # 4096 samples = 93 ms
    assert _pairing_ms(data, frames) < 1e3 / FPS


def test_stamped_audio_on_the_bag_clock_marks_the_first_sample(make_bag: MakeBag) -> None:
    truth = make_bag(audio_stamped=True, audio_header_offset_ns=0, **RECORDER)
    data, frames = _read(truth, ReadOptions(clock="header"))
    assert data.audio is not None
    assert (data.audio.time_source, data.audio.stamp) == ("header", "start")
    assert data.audio.t0_ns == truth.audio_t0_ns  # the stamp is the first sample: no latency
    assert _pairing_ms(data, frames) < 1e3 / FPS
    assert not _foreign(data)


def test_stamped_audio_on_the_monotonic_clock_is_anchored_and_warned(make_bag: MakeBag) -> None:
    truth = make_bag(audio_stamped=True,
                     audio_header_offset_ns=1_700_000_000 * NS_PER_S - MONOTONIC_NS, **RECORDER)
    data, frames = _read(truth, ReadOptions(clock="header"))

    assert data.audio is not None and data.audio.time_source == "receive"
    assert data.audio.t0_ns - truth.audio_t0_ns == LATENCY_NS
    assert data.start_ns <= data.audio.t0_ns <= data.end_ns  # not at -1.69e9 s
    assert _pairing_ms(data, frames) < 1e3 / FPS
    (note,) = _foreign(data)
    # Receive time minus stamp of the first message: the clocks' offset plus one buffer
    # (4096 / 22050 s) plus the latency.
    offset_s = (1_700_000_000 * NS_PER_S - MONOTONIC_NS + round(4096 * NS_PER_S / 22050)
                + LATENCY_NS) / NS_PER_S
    assert note.startswith("audio /audio:") and f"{offset_s:+.3f} s" in note


def test_audio_stamp_override(make_bag: MakeBag) -> None:
    # A node that publishes at the START of its buffer: receive time = first sample.
    truth = make_bag(audio_receive="start", **RECORDER)
    default = read_bag(truth.path).audio
    start = read_bag(truth.path, ReadOptions(audio_stamp="start")).audio
    assert default is not None and start is not None
    assert start.t0_ns - truth.audio_t0_ns == LATENCY_NS
    assert start.t0_ns - default.t0_ns == round(4096 * NS_PER_S / 22050)
    # Header stamps that mark the buffer's END (stamp = first sample + one buffer).
    buffer_ns = round(4096 * NS_PER_S / 22050)
    truth = make_bag(audio_stamped=True, audio_header_offset_ns=-buffer_ns, **RECORDER)
    end = read_bag(truth.path, ReadOptions(clock="header", audio_stamp="end")).audio
    assert end is not None and (end.time_source, end.stamp) == ("header", "end")
    assert end.t0_ns == truth.audio_t0_ns


def test_unstamped_audio_under_header_clock_keeps_receive_time(make_bag: MakeBag) -> None:
    truth = make_bag(**RECORDER)
    data, frames = _read(truth, ReadOptions(clock="header"))
    assert data.audio is not None and data.audio.time_source == "receive"
    assert data.audio.t0_ns - truth.audio_t0_ns == LATENCY_NS
    (note,) = [w for w in data.warnings if "AudioData" in w]
    assert note.startswith("/audio:") and "receive time" in note and "--clock header" in note
    assert _pairing_ms(data, frames) < 1e3 / FPS


def test_camera_and_wrench_stamps_on_another_clock_are_anchored(make_bag: MakeBag) -> None:
    offset = 1_700_000_000 * NS_PER_S - MONOTONIC_NS
    truth = make_bag(header_offset_ns=offset, **RECORDER)
    data, frames = _read(truth, ReadOptions(clock="header"))

    # Anchored at the first message's receive time, the stamps' spacing kept: here the
    # stamps are receive time minus a constant, so they land on the receive times.
    np.testing.assert_array_equal(data.image_times_ns, truth.image_times_ns)
    assert data.wrench is not None and data.wrench.t_ns[0] == truth.start_ns
    assert np.all(np.diff(data.wrench.t_ns) > 0)
    notes = _foreign(data)
    assert len(notes) == 2
    assert any(n.startswith("camera /camera1/color/image_raw:") for n in notes)
    assert any(n.startswith("force /ft_sensor:") for n in notes)
    assert all(f"{offset / NS_PER_S:+.3f} s" in n for n in notes)
    assert not [w for w in data.warnings if "vary by" in w]
    assert _pairing_ms(data, frames) < 1e3 / FPS


def test_foreign_stamps_are_not_warned_about_under_receive_clock(make_bag: MakeBag) -> None:
    truth = make_bag(header_offset_ns=1_700_000_000 * NS_PER_S - MONOTONIC_NS, audio_stamped=True,
                     **RECORDER)
    data = read_bag(truth.path)
    assert not _foreign(data) and not [w for w in data.warnings if "vary by" in w]


def test_audio_stamp_in_config_and_on_the_command_line(make_bag: MakeBag,
                                                       tmp_path: Path) -> None:
    config = tmp_path / "lab.toml"
    config.write_text('[audio]\nstamp = "start"\n')
    assert load_config(config).read.audio_stamp == "start"
    bad = tmp_path / "bad.toml"
    bad.write_text('[audio]\nstamp = "middle"\n')
    with pytest.raises(ConfigError, match="stamp") as err:
        load_config(bad)
    assert str(bad) in str(err.value)

    truth = make_bag(audio_receive="start", **RECORDER)
    offsets = {}
    for args in ([], ["--audio-stamp", "start"], ["--config", str(config)]):
        proc = subprocess.run([CLI, "info", "--json", str(truth.path), *args],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        offsets[" ".join(args)] = json.loads(proc.stdout)["audio"]["offset_s"]
    planted = (truth.audio_t0_ns + LATENCY_NS - truth.start_ns) / NS_PER_S
    assert offsets["--audio-stamp start"] == offsets[f"--config {config}"] == pytest.approx(
        planted, abs=1e-6)
    assert offsets[""] == pytest.approx(planted - 4096 / 22050, abs=1e-6)

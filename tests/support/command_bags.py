"""Bags for the command-function tests, written as real recorders write them: no AudioInfo,
receive times at the end of large buffers, the reader told the audio format."""

from __future__ import annotations

from contact_viewer.streams.options import ReadOptions
from contact_viewer.synthetic import BagSpec

#: Planted contacts, seconds from the bag's first message.
CONTACTS = ((2.0, 4.0), (5.5, 7.0))
#: How far a found contact edge may lie from the planted one, seconds.
TOLERANCE_S = 0.05
#: The robot recorder: 44.1 kHz stereo float, 8192-sample buffers, no AudioInfo.
ROBOT_READ = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")


def probe_spec(label: str = "leaf", seed: int = 1) -> BagSpec:
    """A hand-held probe bag: 22050 Hz mono S16LE in 4096-sample buffers, no AudioInfo."""
    return BagSpec(label=label, seed=seed, duration_s=8.0, contacts=CONTACTS,
                   samples_per_message=4096, audio_info=False, width=64, height=48, fps=10.0)


def robot_spec(label: str = "trunk", seed: int = 3) -> BagSpec:
    """A robot bag: the robot's steady hum, 44.1 kHz stereo F32LE in 8192-sample buffers
    received in bursts, no AudioInfo."""
    return BagSpec(label=label, seed=seed, duration_s=8.0, contacts=CONTACTS,
                   embodiment="robot", sample_rate=44100, channels=2, audio_format="F32LE",
                   samples_per_message=8192, audio_info=False, bursty=True, width=64,
                   height=48, fps=10.0)


def assert_planted(found: list[tuple[float, float]],
                   planted: tuple[tuple[float, float], ...] = CONTACTS) -> None:
    """Found contacts are the planted ones, edge by edge within TOLERANCE_S."""
    assert len(found) == len(planted), (found, planted)
    for (s, e), (ps, pe) in zip(found, planted, strict=True):
        assert abs(s - ps) <= TOLERANCE_S and abs(e - pe) <= TOLERANCE_S, (found, planted)

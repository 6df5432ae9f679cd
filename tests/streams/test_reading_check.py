"""The reading check on real bags: a misfit reading is stopped at the first seconds, before
any audio reaches a viewer; the byte rate of bursty messages; AudioInfo that cannot be right."""

from __future__ import annotations

from pathlib import Path

import pytest
from format_bags import write_format_bag
from rosbags.highlevel import AnyReader

from contact_viewer.bag.msgdefs import typestore_with_audio
from contact_viewer.errors import StreamError
from contact_viewer.streams.audio import CHECK_SPAN_S, format_from_info
from contact_viewer.streams.diagnose import Reading
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.reading_check import message_bytes_per_s
from contact_viewer.synthetic import BagTruth

RIGHT = "--audio-format F32LE --audio-rate 44100 --audio-channels 2"


def test_a_misfit_reading_stops_before_any_audio_is_handed_on(stereo_f32_bag: BagTruth
                                                              ) -> None:
    """The 15 s stereo F32 bag read at 8 kHz mono S16 (22 times too long): the error comes
    after the first seconds of messages, with no audio block handed to the sink and only the
    frames of those seconds seen."""
    blocks: list[int] = []
    frames: list[int] = []
    with pytest.raises(StreamError) as err:
        read_bag(stereo_f32_bag.path, ReadOptions(audio_rate=8000),
                 audio_sink=lambda i, b, sr, t0: blocks.append(b.shape[0]),
                 frame_sink=lambda frame: frames.append(frame.t_ns))
    message = str(err.value)
    assert str(stereo_f32_bag.path) in message and "S16LE, 8000 Hz, 1 ch" in message
    assert f"the bytes fit {RIGHT}" in message and "--force-reading" in message
    assert blocks == []
    # The camera's frames up to the check (30 fps, ~3 s), not the bag's 15 s of them.
    seen_s = (max(frames) - stereo_f32_bag.start_ns) / 1e9
    assert CHECK_SPAN_S - 0.5 < seen_s < CHECK_SPAN_S + 1.0, seen_s
    assert len(frames) < stereo_f32_bag.image_times_ns.size / 3

    forced = read_bag(stereo_f32_bag.path, ReadOptions(audio_rate=8000, force_reading=True))
    assert forced.audio is not None and forced.audio.sample_rate == 8000


def test_audio_starts_reaching_the_sink_once_checked(stereo_f32_bag: BagTruth) -> None:
    """With ``auto`` the blocks are handed on once the format is chosen, all in it."""
    blocks: list[tuple[int, int]] = []
    data = read_bag(stereo_f32_bag.path, ReadOptions(audio_format="auto"),
                    audio_sink=lambda i, b, sr, t0: blocks.append((sr, b.shape[1])))
    assert data.audio is not None and (data.audio.format, data.audio.sample_rate) == (
        "F32LE", 44100)
    assert len(blocks) > 1 and set(blocks) == {(44100, 2)}


def test_the_byte_rate_of_bursty_messages(stereo_f32_bag: BagTruth) -> None:
    """Messages received 8 at a time (2 µs apart): the least-squares rate over the first 3 s
    is the true one within 1 %, where the first and last message's times are 3 % off or more."""
    early: list[tuple[int, int]] = []
    received = 0
    with AnyReader([stereo_f32_bag.path], default_typestore=typestore_with_audio(1)) as reader:
        conns = [c for c in reader.connections if c.topic == "/audio"]
        for conn, t_ns, raw in reader.messages(connections=conns):
            if early and t_ns - early[0][0] >= CHECK_SPAN_S * 1e9:
                break
            early.append((t_ns, received))
            received += len(reader.deserialize(raw, conn.msgtype).data)
    true_rate = 44100 * 2 * 4
    assert message_bytes_per_s(early) == pytest.approx(true_rate, rel=0.01)
    endpoints = early[-1][1] / ((early[-1][0] - early[0][0]) / 1e9)
    assert abs(endpoints / true_rate - 1) > 0.03
    assert message_bytes_per_s(early[:1]) is None
    assert message_bytes_per_s([(5, 0), (5, 100)]) is None


def test_audio_info_that_cannot_be_right(tmp_path: Path) -> None:
    """A rate no sound card records is refused where the AudioInfo is read; an AudioInfo whose
    rate misfits the messages is an error too, unless forced."""
    with pytest.raises(StreamError, match=r"sample_rate=3 Hz, which no sound card records "
                                          r"\(1000 to 768000 Hz\)"):
        format_from_info(channels=1, sample_rate=3, sample_format="S16LE",
                         coding_format="wave", topic="/a")
    truth = Reading("S16LE", 22050, 1)
    right = write_format_bag(tmp_path / "right_leaf1.bag", truth, info_rate=22050)
    data = read_bag(right.path)
    assert data.audio is not None and data.audio.sample_rate == 22050
    assert not [w for w in data.warnings if "would last" in w or "AudioInfo" in w]

    wrong = write_format_bag(tmp_path / "wrong_leaf1.bag", truth, info_rate=16000)
    with pytest.raises(StreamError) as err:
        read_bag(wrong.path, ReadOptions(audio_rate=22050))
    message = str(err.value)
    assert "read as its AudioInfo says S16LE, 16000 Hz, 1 ch" in message
    assert "the bytes fit S16LE, 22050 Hz, 1 ch: the AudioInfo is wrong" in message
    forced = read_bag(wrong.path, ReadOptions(force_reading=True))
    assert forced.audio is not None and forced.audio.sample_rate == 16000

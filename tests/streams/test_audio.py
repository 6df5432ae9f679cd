"""Audio decoding on real bags: AudioInfo or options, mono / stereo, bursts, NaN, bad codings."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer

from contact_viewer.bag.msgdefs import AUDIO_DATA, AUDIO_INFO, typestore_with_audio
from contact_viewer.errors import ParameterError, StreamError
from contact_viewer.streams.audio import (
    SAMPLE_FORMATS,
    AudioFormat,
    decode_pcm,
    format_from_info,
    normalize_format_name,
)
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth

STEREO_OPTIONS = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")
_DURATION_WARNING = "decoded audio lasts"


def _raw_audio_bytes(path: Path) -> tuple[bytes, list[int]]:
    """All /audio payload bytes and receive times, read with plain rosbags (the reference)."""
    payload = bytearray()
    times: list[int] = []
    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.topic == "/audio"]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            payload += bytes(msg.audio.data if hasattr(msg, "audio") else msg.data)
            times.append(t_ns)
    return bytes(payload), times


def _write_ros1(path: Path, messages: Iterable[tuple[str, str, int, Any]]) -> Path:
    """A ROS 1 bag of (topic, msgtype, time ns, message) written with rosbags."""
    store = typestore_with_audio(1)
    conns: dict[str, Any] = {}
    with Writer(path) as writer:
        for topic, msgtype, t_ns, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t_ns, store.serialize_ros1(msg, msgtype))
    return path


def _audio_messages(
    chunks: list[np.ndarray], *, info: dict[str, Any] | None, info_after: int = 0,
    t0_ns: int = 1_000_000_000, sample_rate: int = 16000, spm: int = 256,
) -> list[tuple[str, str, int, Any]]:
    """Messages as a recorder publishes them: sample 0 at ``t0_ns``, message k received when
    its buffer is full (``t0_ns + (k + 1) * spm / sample_rate``) plus 1 ns of latency."""
    store = typestore_with_audio(1)
    msgs: list[tuple[str, str, int, Any]] = []
    for k, chunk in enumerate(chunks):
        t_ns = t0_ns + round((k + 1) * spm * 1e9 / sample_rate)
        if info is not None and k == info_after:
            msgs.append(("/audio_info", AUDIO_INFO, t_ns, store.types[AUDIO_INFO](**info)))
        data = np.ascontiguousarray(chunk).reshape(-1).view(np.uint8)
        msgs.append(("/audio", AUDIO_DATA, t_ns + 1, store.types[AUDIO_DATA](data=data)))
    return msgs


def _info(sample_format: str, *, channels: int = 1, rate: int = 16000,
          coding: str = "wave") -> dict[str, Any]:
    return {"channels": channels, "sample_rate": rate, "sample_format": sample_format,
            "bitrate": 0, "coding_format": coding}


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag"])
def test_audio_with_audio_info(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    data = read_bag(truth.path)
    audio = data.audio
    assert audio is not None
    assert (audio.sample_rate, audio.channels, audio.format) == (
        truth.sample_rate, truth.channels, truth.audio_format)
    assert audio.n_samples == truth.n_audio_samples
    assert audio.t0_ns == truth.audio_t0_ns
    assert audio.duration_s == pytest.approx(truth.n_audio_samples / truth.sample_rate)
    assert audio.topic == "/audio"
    assert not [w for w in data.warnings if "AudioInfo" in w or _DURATION_WARNING in w]

    raw, _ = _raw_audio_bytes(truth.path)
    expected = np.frombuffer(raw, "<i2").astype(np.float32) / 32768.0
    np.testing.assert_array_equal(audio.mono, expected)
    assert audio.samples.dtype == np.float32
    assert np.abs(audio.samples).max() <= 1.0


def test_stereo_f32_without_audio_info_is_mixed_to_mono(stereo_f32_bag: BagTruth) -> None:
    truth = stereo_f32_bag
    data = read_bag(truth.path, STEREO_OPTIONS)
    audio = data.audio
    assert audio is not None
    assert (audio.sample_rate, audio.channels, audio.format) == (44100, 2, "F32LE")
    assert audio.n_samples == truth.n_audio_samples

    raw, _ = _raw_audio_bytes(truth.path)
    interleaved = np.frombuffer(raw, "<f4").reshape(-1, 2)
    np.testing.assert_array_equal(audio.samples, interleaved)
    np.testing.assert_allclose(audio.mono, interleaved.mean(axis=1), rtol=1e-6, atol=1e-7)
    assert audio.mono.shape == (truth.n_audio_samples,)
    # The channels differ (the generator scales the contact on channel 1), so the mix is real.
    assert not np.array_equal(audio.mono, interleaved[:, 0])

    # All three options given and right: nothing asks for them again.
    assert not [w for w in data.warnings if "AudioInfo" in w or "--audio-" in w
                or _DURATION_WARNING in w], data.warnings


def test_bursty_receive_times_sample_times_from_sample_count(stereo_f32_bag: BagTruth) -> None:
    truth = stereo_f32_bag
    audio = read_bag(truth.path, STEREO_OPTIONS).audio
    assert audio is not None
    _, receive = _raw_audio_bytes(truth.path)
    spm = truth.spec.samples_per_message

    # The bag really is bursty: the second message arrives microseconds after the first.
    assert 0 < receive[1] - receive[0] < 1_000_000
    # The first message is received when its buffer is full: sample 0 is one buffer earlier.
    assert audio.t0_ns == truth.audio_t0_ns == receive[0] - round(spm * 1e9 / truth.sample_rate)

    times = audio.times_ns()
    assert times.shape == (truth.n_audio_samples,)
    assert times.dtype == np.int64
    assert np.all(np.diff(times) > 0)
    # Sample k * spm is the first of message k: at t0 + k * spm / rate, not at its receive time.
    k = np.arange(truth.n_audio_messages)
    expected = truth.audio_t0_ns + np.round(k * spm * 1e9 / truth.sample_rate).astype(np.int64)
    np.testing.assert_allclose(times[k * spm], expected, atol=1)
    # Message 7 arrives in the first burst, 2 µs after message 0, but its first sample is
    # 7 buffers in.
    assert abs(int(times[7 * spm]) - receive[7]) > 5 * spm * 1e9 / truth.sample_rate
    assert times[-1] == truth.audio_t0_ns + (truth.n_audio_samples - 1) * 10**9 // 44100


def test_audio_data_stamped(make_bag: Callable[..., BagTruth]) -> None:
    truth = make_bag(audio_stamped=True, duration_s=2.0, contacts=((0.5, 1.5),),
                     image_encoding=None, wrench=False)
    assert truth.topics["/audio"] == "audio_common_msgs/msg/AudioDataStamped"
    audio = read_bag(truth.path).audio
    assert audio is not None
    assert audio.n_samples == truth.n_audio_samples
    assert audio.t0_ns == truth.audio_t0_ns
    raw, _ = _raw_audio_bytes(truth.path)
    np.testing.assert_array_equal(audio.mono, np.frombuffer(raw, "<i2") / np.float32(32768))


def test_wrong_rate_is_an_error_naming_the_reading_that_fits(
        make_bag: Callable[..., BagTruth]) -> None:
    """A 16 kHz bag without AudioInfo read at 22.05 or 44.1 kHz: refused before the work,
    naming the options that fit; --force-reading reads it with the warning; the named
    options read it without one."""
    truth = make_bag(audio_info=False, sample_rate=16000, duration_s=5.0,
                     contacts=((1.0, 2.0),), image_encoding=None)
    right = "--audio-format S16LE --audio-rate 16000 --audio-channels 1"
    for options in (ReadOptions(), ReadOptions(audio_rate=44100)):
        rate = options.audio_rate or 22050
        with pytest.raises(StreamError) as err:
            read_bag(truth.path, options)
        message = str(err.value)
        assert str(truth.path) in message and f"S16LE, {rate} Hz, 1 ch" in message
        assert right in message and "--force-reading" in message
        forced = read_bag(truth.path, replace(options, force_reading=True))
        assert forced.audio is not None and forced.audio.sample_rate == rate
        warning = next(w for w in forced.warnings if _DURATION_WARNING in w)
        assert f"{rate} Hz" in warning and right in warning

    fitted = read_bag(truth.path, ReadOptions(audio_rate=16000))
    assert fitted.audio is not None and fitted.audio.n_samples == truth.n_audio_samples
    assert not [w for w in fitted.warnings if _DURATION_WARNING in w or "look like" in w]
    # Only the options not given are asked for.
    assert [w for w in fitted.warnings if "no AudioInfo" in w] == [
        "/audio: no AudioInfo; assuming S16LE, 16000 Hz, 1 ch (set --audio-format/"
        "--audio-channels)"]


def test_audio_rate_option_ignored_when_bag_has_audio_info(ros1_bag: BagTruth) -> None:
    data = read_bag(ros1_bag.path, ReadOptions(audio_rate=16000))
    assert data.audio is not None and data.audio.sample_rate == ros1_bag.sample_rate
    assert any("--audio-rate 16000 ignored" in w for w in data.warnings)


def test_nan_and_inf_samples_are_zeroed_with_a_warning(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    chunks = [rng.uniform(-0.5, 0.5, 256).astype("<f4") for _ in range(6)]
    bad = {(1, 10): np.nan, (3, 0): np.inf, (3, 255): -np.inf, (5, 100): np.nan}
    for (k, i), value in bad.items():
        chunks[k][i] = value
    path = _write_ros1(tmp_path / "nan_leaf1.bag", _audio_messages(chunks, info=_info("F32LE")))

    data = read_bag(path)
    audio = data.audio
    assert audio is not None
    expected = np.concatenate(chunks)
    is_bad = ~np.isfinite(expected)
    assert int(is_bad.sum()) == len(bad)
    assert np.all(np.isfinite(audio.samples))
    np.testing.assert_array_equal(audio.mono[is_bad], 0.0)
    np.testing.assert_array_equal(audio.mono[~is_bad], expected[~is_bad])
    warning = next(w for w in data.warnings if "NaN" in w)
    assert f"{len(bad)} NaN/Inf" in warning and "/audio" in warning


@pytest.mark.parametrize("coding", ["mp3", "opus"])
def test_unsupported_coding_raises_stream_error(coding: str, tmp_path: Path) -> None:
    chunks = [np.zeros(256, "<i2") for _ in range(3)]
    path = _write_ros1(tmp_path / f"{coding}_leaf1.bag",
                       _audio_messages(chunks, info=_info("S16LE", coding=coding)))
    with pytest.raises(StreamError, match=coding) as err:
        read_bag(path)
    assert "/audio_info" in str(err.value)


def test_audio_info_after_the_first_audio_messages(tmp_path: Path) -> None:
    """Payloads are kept until AudioInfo arrives, then decoded with its format."""
    rng = np.random.default_rng(1)
    chunks = [rng.uniform(-1, 1, (256, 2)).astype("<f4") for _ in range(8)]
    messages = _audio_messages(chunks, info=_info("F32LE", channels=2, rate=16000), info_after=3)
    path = _write_ros1(tmp_path / "late_info_leaf1.bag", messages)
    blocks: list[tuple[int, np.ndarray, int, int]] = []

    data = read_bag(path, audio_sink=lambda i, b, sr, t0: blocks.append((i, b.copy(), sr, t0)))

    audio = data.audio
    assert audio is not None
    assert (audio.channels, audio.format, audio.sample_rate) == (2, "F32LE", 16000)
    np.testing.assert_array_equal(audio.samples, np.concatenate(chunks))
    # Sample 0 is planted at 1 s (+1 ns latency); the first buffer's length comes from the
    # AudioInfo's format (256 stereo F32 frames = 16 ms), not the fallback (S16LE mono: 64 ms).
    assert audio.t0_ns == 1_000_000_001
    assert not [w for w in data.warnings if "no AudioInfo" in w]
    assert blocks and all(sr == 16000 and t0 == audio.t0_ns for _, _, sr, t0 in blocks)


def test_audio_sink_blocks_add_up_to_the_stream(stereo_f32_bag: BagTruth) -> None:
    blocks: list[tuple[int, np.ndarray]] = []
    data = read_bag(stereo_f32_bag.path, STEREO_OPTIONS,
                    audio_sink=lambda i, b, sr, t0: blocks.append((i, b.copy())))
    assert data.audio is not None
    assert len(blocks) > 1  # streamed in several blocks, not all at the end
    starts = [i for i, _ in blocks]
    assert starts == list(np.cumsum([0] + [b.shape[0] for _, b in blocks[:-1]]))
    np.testing.assert_array_equal(np.concatenate([b for _, b in blocks]), data.audio.samples)


def test_trailing_partial_frame_is_dropped_with_a_warning(tmp_path: Path) -> None:
    chunks = [np.arange(256, dtype="<i2"), np.arange(255, dtype="<i2")]
    messages = _audio_messages(chunks, info=_info("S16LE", channels=2))
    path = _write_ros1(tmp_path / "odd_leaf1.bag", messages)
    data = read_bag(path)
    assert data.audio is not None
    assert data.audio.n_samples == (256 + 255) // 2
    assert any("trailing bytes" in w for w in data.warnings)


# --- decode_pcm / format parsing, against numpy references --------------------------------

def _frames(values: np.ndarray, channels: int) -> np.ndarray:
    return values.reshape(-1, channels)


@pytest.mark.parametrize("fmt", ["S8", "S16LE", "S16BE", "S32LE", "S32BE", "F32LE", "F32BE",
                                 "F64LE"])
def test_decode_pcm_formats(fmt: str) -> None:
    dtype, scale = SAMPLE_FORMATS[fmt]
    rng = np.random.default_rng(len(fmt))
    if scale is None:
        values = rng.uniform(-1, 1, 64).astype(dtype)
        expected = values.astype(np.float32)
    else:
        info = np.iinfo(np.dtype(dtype))
        values = rng.integers(info.min, info.max, 64, endpoint=True).astype(dtype)
        values[:2] = (info.min, info.max)
        expected = (values.astype(np.float64) / scale).astype(np.float32)
    out = decode_pcm(values.tobytes(), AudioFormat(8000, 2, fmt))
    assert out.shape == (32, 2) and out.dtype == np.float32
    np.testing.assert_allclose(out, _frames(expected, 2), rtol=1e-6)


def test_decode_pcm_s24le_and_u8() -> None:
    ints = np.array([0, 1, -1, 2**23 - 1, -(2**23), 12345], dtype=np.int32)
    packed = np.stack([(ints >> s) & 0xFF for s in (0, 8, 16)], axis=1).astype(np.uint8)
    out = decode_pcm(packed.tobytes(), AudioFormat(8000, 1, "S24LE"))
    np.testing.assert_allclose(out[:, 0], ints / 2.0**23, rtol=1e-6)

    u8 = np.array([0, 128, 255, 64], np.uint8)
    out = decode_pcm(u8.tobytes(), AudioFormat(8000, 2, "U8"))
    np.testing.assert_allclose(out, ((u8.astype(np.float32) - 128) / 128).reshape(-1, 2))


@pytest.mark.parametrize(("name", "canon"), [("s16le", "S16LE"), ("S16_LE", "S16LE"),
                                             ("float32", "F32LE"), ("f32-le", "F32LE"),
                                             ("int16", "S16LE")])
def test_normalize_format_name(name: str, canon: str) -> None:
    assert normalize_format_name(name) == canon


def test_format_from_info_refuses_bad_values() -> None:
    ok = format_from_info(channels=2, sample_rate=48000, sample_format="S16LE",
                          coding_format="wave", topic="/a")
    assert (ok.sample_rate, ok.channels, ok.sample_format, ok.source) == (
        48000, 2, "S16LE", "AudioInfo")
    with pytest.raises(StreamError, match="mp3"):
        format_from_info(channels=1, sample_rate=16000, sample_format="S16LE",
                         coding_format="mp3", topic="/a")
    with pytest.raises(StreamError, match="ALAW"):
        format_from_info(channels=1, sample_rate=16000, sample_format="ALAW",
                         coding_format="wave", topic="/a")
    with pytest.raises(StreamError, match="channels=0"):
        format_from_info(channels=0, sample_rate=16000, sample_format="S16LE",
                         coding_format="wave", topic="/a")


def test_unsupported_audio_format_option(ros1_bag: BagTruth) -> None:
    """Refused where the option is made, before any bag is read, naming the value."""
    with pytest.raises(ParameterError, match="audio_format='mulaw' is out of range: must be "
                                             "one of 'S8', 'U8', 'S16LE'"):
        ReadOptions(audio_format="mulaw")
    # Aliases the decoder knows are accepted.
    assert read_bag(ros1_bag.path, ReadOptions(audio_format="int16")).audio is not None

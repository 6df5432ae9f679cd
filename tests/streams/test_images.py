"""Camera frames read from real bags: raw encodings, JPEG / PNG passthrough, compressedDepth,
QOI."""

from __future__ import annotations

import io
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_typestore

from contact_viewer.errors import StreamError
from contact_viewer.streams.frames import frame_jpeg, frame_rgb
from contact_viewer.streams.images import (
    decode_compressed_image,
    decode_raw_image,
    parse_compressed_format,
)
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import ImageFrame
from contact_viewer.synthetic import BagTruth
from contact_viewer.synthetic.scene import to_mono8

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
T0 = 1_600_000_000_000_000_000
W, H = 160, 120


def _frames(path: Path) -> list[ImageFrame]:
    frames: list[ImageFrame] = []
    read_bag(path, frame_sink=frames.append)
    return frames


def _raw_image_data(path: Path) -> list[bytes]:
    """The ``data`` field of every camera message, read with plain rosbags (the reference)."""
    from contact_viewer.bag.msgdefs import typestore_with_audio

    out = []
    with AnyReader([path], default_typestore=typestore_with_audio(2)) as reader:
        conns = [c for c in reader.connections if c.msgtype in (IMAGE, COMPRESSED)]
        for conn, _, raw in reader.messages(connections=conns):
            out.append(bytes(reader.deserialize(raw, conn.msgtype).data))
    return out


def _write_camera_bag(path: Path, msgtype: str, payloads: list[dict[str, Any]]) -> Path:
    """A ROS 1 bag with one camera topic; each payload holds the message's fields but header."""
    store = get_typestore(Stores.ROS1_NOETIC)
    types = store.types
    topic = "/camera/image_raw" + ("/compressed" if msgtype == COMPRESSED else "")
    with Writer(path) as writer:
        conn = writer.add_connection(topic, msgtype, typestore=store)
        for k, fields in enumerate(payloads):
            t_ns = T0 + k * 33_333_333
            stamp = types["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
            header = types["std_msgs/msg/Header"](seq=k, stamp=stamp, frame_id="cam")
            msg = types[msgtype](header=header, **fields)
            writer.write(conn, t_ns, store.serialize_ros1(msg, msgtype))
    return path


def _expected_pixels(first: np.ndarray, encoding: str) -> tuple[np.ndarray, str]:
    if encoding in ("rgb8", "bgr8"):
        return first, "RGB"
    if encoding in ("rgba8", "bgra8"):
        alpha = np.full((*first.shape[:2], 1), 255, np.uint8)
        return np.concatenate([first, alpha], axis=2), "RGBA"
    if encoding == "mono8":
        return to_mono8(first), "L"
    return to_mono8(first).astype(np.uint16) * 257, "depth"


@pytest.mark.parametrize("encoding", ["rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16"])
def test_raw_encodings(encoding: str, make_bag: Callable[..., BagTruth]) -> None:
    truth = make_bag(image_encoding=encoding, duration_s=0.4, contacts=(), wrench=False)
    assert truth.first_image is not None
    frames = _frames(truth.path)

    assert [f.t_ns for f in frames] == truth.image_times_ns.tolist()
    assert all(f.topic == truth.image_topic and f.encoded is None for f in frames)
    expected, model = _expected_pixels(truth.first_image, encoding)
    first = frames[0]
    assert first.color_model == model
    assert first.pixels is not None
    assert first.pixels.dtype == expected.dtype
    np.testing.assert_array_equal(first.pixels, expected)


def test_raw_image_times_without_frame_sink(ros1_bag: BagTruth) -> None:
    data = read_bag(ros1_bag.path)
    assert data.image_topic == ros1_bag.image_topic
    np.testing.assert_array_equal(data.image_times_ns, ros1_bag.image_times_ns)


def test_mono16_big_endian_and_8bit_bigendian_flag(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    depth = rng.integers(0, 65535, (H, W), dtype=np.uint16, endpoint=True)
    depth[0, :4] = (0x0102, 0xFF00, 0x00FF, 0xFFFF)
    rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8, endpoint=True)
    payloads = [
        {"height": H, "width": W, "encoding": "mono16", "is_bigendian": 1, "step": 2 * W,
         "data": np.frombuffer(depth.astype(">u2").tobytes(), np.uint8)},
        {"height": H, "width": W, "encoding": "mono16", "is_bigendian": 0, "step": 2 * W,
         "data": np.frombuffer(depth.astype("<u2").tobytes(), np.uint8)},
        # is_bigendian on 8-bit data means nothing; real cameras set it anyway.
        {"height": H, "width": W, "encoding": "rgb8", "is_bigendian": 1, "step": 3 * W,
         "data": rgb.reshape(-1)},
    ]
    path = _write_camera_bag(tmp_path / "be_leaf1.bag", IMAGE, payloads)

    frames = _frames(path)

    assert len(frames) == 3
    for f in frames[:2]:
        assert f.color_model == "depth" and f.pixels is not None
        assert f.pixels.dtype == np.uint16
        np.testing.assert_array_equal(f.pixels, depth)
    assert frames[2].pixels is not None
    np.testing.assert_array_equal(frames[2].pixels, rgb)


def test_row_padding_is_removed(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8, endpoint=True)
    step = 3 * W + 16
    padded = np.full((H, step), 7, np.uint8)
    padded[:, : 3 * W] = rgb.reshape(H, -1)
    path = _write_camera_bag(tmp_path / "pad_leaf1.bag", IMAGE, [
        {"height": H, "width": W, "encoding": "bgr8", "is_bigendian": 0, "step": step,
         "data": padded.reshape(-1)}])
    (frame,) = _frames(path)
    assert frame.pixels is not None
    np.testing.assert_array_equal(frame.pixels, rgb[..., ::-1])


def test_jpeg_passthrough_ros2(mcap_bag: BagTruth) -> None:
    frames = _frames(mcap_bag.path)
    raw = _raw_image_data(mcap_bag.path)
    assert len(frames) == len(raw) == mcap_bag.image_times_ns.size
    assert [f.t_ns for f in frames] == mcap_bag.image_times_ns.tolist()
    for frame, data in zip(frames, raw, strict=True):
        assert frame.media_type == "image/jpeg"
        assert frame.encoded == data  # bytes unchanged
        assert frame.pixels is None
    with Image.open(io.BytesIO(frames[0].encoded or b"")) as img:
        decoded = np.asarray(img.convert("RGB"), np.int16)
    assert mcap_bag.first_image is not None
    assert np.abs(decoded - mcap_bag.first_image).mean() < 6  # lossy, but the same picture


def test_png_passthrough_is_lossless(make_bag: Callable[..., BagTruth]) -> None:
    truth = make_bag(image_encoding="png", duration_s=0.3, contacts=(), wrench=False)
    frames = _frames(truth.path)
    raw = _raw_image_data(truth.path)
    assert [f.encoded for f in frames] == raw
    assert {f.media_type for f in frames} == {"image/png"}
    with Image.open(io.BytesIO(frames[0].encoded or b"")) as img:
        np.testing.assert_array_equal(np.asarray(img.convert("RGB")), truth.first_image)


def _png(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="PNG")
    return buf.getvalue()


def test_compressed_depth_16uc1_and_png_16bit(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    depth = rng.integers(0, 10_000, (H, W), dtype=np.uint16)
    png = _png(depth)
    payloads = [
        {"format": "16UC1; compressedDepth",
         "data": np.frombuffer(struct.pack("<iff", 0, 0.0, 0.0) + png, np.uint8)},
        {"format": "16UC1; png compressed ", "data": np.frombuffer(png, np.uint8)},
    ]
    path = _write_camera_bag(tmp_path / "depth_leaf1.bag", COMPRESSED, payloads)

    depth_frame, png_frame = _frames(path)

    assert depth_frame.color_model == "depth" and depth_frame.encoded is None
    assert depth_frame.pixels is not None and depth_frame.pixels.dtype == np.uint16
    np.testing.assert_array_equal(depth_frame.pixels, depth)
    assert png_frame.media_type == "image/png" and png_frame.encoded == png


def test_compressed_depth_32fc1_inverse_depth() -> None:
    depth_m = np.linspace(0.5, 4.0, H * W).reshape(H, W)
    depth_m[0, 0] = 0.0  # no reading
    quant_a, quant_b = 100.0, -10.0
    v = np.where(depth_m > 0, np.round(quant_a / np.maximum(depth_m, 1e-9) + quant_b), 0)
    raw = struct.pack("<iff", 0, quant_a, quant_b) + _png(v.astype(np.uint16))
    frame = decode_compressed_image(data=raw, fmt="32FC1; compressedDepth", t_ns=5, topic="/d")
    assert frame.pixels is not None and frame.pixels.dtype == np.uint16
    assert frame.pixels[0, 0] == 0
    # Quantised inverse depth: the error grows with depth; 4 m at A=100 is within ~2 %.
    np.testing.assert_allclose(frame.pixels[1:].astype(float), depth_m[1:] * 1000, rtol=0.03)


def test_compressed_depth_without_png_is_refused() -> None:
    with pytest.raises(StreamError, match="12-byte header"):
        decode_compressed_image(data=b"\0" * 12 + b"junk", fmt="16UC1; compressedDepth",
                                t_ns=1, topic="/d")


@pytest.mark.parametrize(
    ("fmt", "expected"),
    [
        ("rgb8; jpeg compressed bgr8", ("rgb8", "jpeg")),
        ("16UC1; png compressed ", ("16uc1", "png")),
        ("16UC1; compressedDepth", ("16uc1", "compresseddepth")),
        ("32FC1; compressedDepth png", ("32fc1", "compresseddepth")),
        ("qoi; rgb8", ("rgb8", "qoi")),
        ("jpeg", ("", "jpeg")),
        ("png", ("", "png")),
        ("", ("", "")),
    ],
)
def test_parse_compressed_format(fmt: str, expected: tuple[str, str]) -> None:
    assert parse_compressed_format(fmt) == expected


def test_media_type_comes_from_the_bytes_not_the_format_string() -> None:
    rgb = np.zeros((16, 16, 3), np.uint8)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="JPEG")
    frame = decode_compressed_image(data=buf.getvalue(), fmt="png", t_ns=1, topic="/c")
    assert frame.media_type == "image/jpeg" and frame.encoded == buf.getvalue()


def _qoi(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array).save(buf, format="QOI")
    return buf.getvalue()


def test_qoi_frames_in_a_bag_decode_to_their_pixels(tmp_path: Path) -> None:
    """QOI frames written by Pillow, as the qoi image_transport plugin names them."""
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8, endpoint=True)
    rgb[:40] = (10, 200, 30)  # runs, which QOI codes differently from noise
    rgba = np.concatenate([rgb[::-1], rng.integers(0, 255, (H, W, 1), np.uint8)], axis=2)
    qoi_rgb, qoi_rgba = _qoi(rgb), _qoi(rgba)
    assert qoi_rgb[:4] == b"qoif" and len(qoi_rgb) < rgb.size  # really QOI, compressed
    path = _write_camera_bag(tmp_path / "qoi_leaf1.bag", COMPRESSED, [
        {"format": "qoi; rgb8", "data": np.frombuffer(qoi_rgb, np.uint8)},
        {"format": "qoi; rgba8", "data": np.frombuffer(qoi_rgba, np.uint8)},
    ])

    frames: list[ImageFrame] = []
    warnings = read_bag(path, frame_sink=frames.append).warnings

    assert not [w for w in warnings if "skipped" in w]
    first, second = frames
    assert [first.t_ns, second.t_ns] == [T0, T0 + 33_333_333]
    assert first.encoded is None and first.color_model == "RGB"
    assert first.pixels is not None and first.pixels.dtype == np.uint8
    np.testing.assert_array_equal(first.pixels, rgb)
    assert second.color_model == "RGBA" and second.pixels is not None
    np.testing.assert_array_equal(second.pixels, rgba)
    # What the viewer logs: the RGB picture, and a JPEG of it.
    np.testing.assert_array_equal(frame_rgb(second), rgba[..., :3])
    with Image.open(io.BytesIO(frame_jpeg(first))) as img:
        assert img.format == "JPEG" and img.size == (W, H)


def test_damaged_qoi_frame_is_skipped_and_named(tmp_path: Path) -> None:
    good = _qoi(np.full((H, W, 3), 90, np.uint8))
    path = _write_camera_bag(tmp_path / "badqoi_leaf1.bag", COMPRESSED, [
        {"format": "qoi; rgb8", "data": np.frombuffer(b"qoif\0\0\0\x10", np.uint8)},
        {"format": "qoi; rgb8", "data": np.frombuffer(good, np.uint8)},
    ])
    frames: list[ImageFrame] = []
    warnings = read_bag(path, frame_sink=frames.append).warnings
    assert len(frames) == 1 and frames[0].pixels is not None
    assert int(frames[0].pixels[0, 0, 0]) == 90
    (note,) = [w for w in warnings if "skipped" in w]
    assert "1 frame(s) of /camera/image_raw/compressed" in note and "QOI" in note
    with pytest.raises(StreamError, match="QOI image on /c"):
        decode_compressed_image(data=b"qoif\0\0\0\x10", fmt="qoi; rgb8", t_ns=1, topic="/c")


def test_bad_raw_images_are_refused() -> None:
    data = np.zeros(10, np.uint8)
    with pytest.raises(StreamError, match="yuv422"):
        decode_raw_image(data=data, encoding="yuv422", height=2, width=2, step=4,
                         is_bigendian=False, t_ns=1, topic="/c")
    with pytest.raises(StreamError, match="too few"):
        decode_raw_image(data=data, encoding="rgb8", height=2, width=2, step=6,
                         is_bigendian=False, t_ns=1, topic="/c")

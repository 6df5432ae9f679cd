"""Decoding ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` into ImageFrames.

Compressed JPEG / PNG frames are passed through untouched (the viewer decodes them);
raw frames become numpy arrays. ``compressedDepth`` (12-byte header + PNG) is decoded to
a uint16 depth array because a viewer cannot read the header. QOI frames (the ``qoi``
image_transport plugin, format ``"qoi; rgb8"``) are decoded with Pillow (>= 9.5 reads QOI)
to RGB / RGBA pixels, since a viewer does not read QOI.
"""

from __future__ import annotations

import io
import struct

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import StreamError
from contact_viewer.streams.types import ImageFrame

#: Raw encodings: (channels, dtype, color model after conversion).
RAW_ENCODINGS: dict[str, tuple[int, str, str]] = {
    "rgb8": (3, "u1", "RGB"),
    "bgr8": (3, "u1", "RGB"),
    "rgba8": (4, "u1", "RGBA"),
    "bgra8": (4, "u1", "RGBA"),
    "mono8": (1, "u1", "L"),
    "8uc1": (1, "u1", "L"),
    "8uc3": (3, "u1", "RGB"),
    "mono16": (1, "u2", "depth"),
    "16uc1": (1, "u2", "depth"),
}

JPEG_MAGIC = b"\xff\xd8"
PNG_MAGIC = b"\x89PNG"
_QOI_MAGIC = b"qoif"


def decode_raw_image(
    *, data: npt.NDArray[np.uint8], encoding: str, height: int, width: int, step: int,
    is_bigendian: bool, t_ns: int, topic: str,
) -> ImageFrame:
    """A ``sensor_msgs/Image`` to an ImageFrame with RGB / RGBA / L / depth pixels.

    Row padding (``step`` larger than width * pixel size) is removed; 16-bit data honours
    ``is_bigendian`` (the flag is meaningless for 8-bit data and ignored there).
    """
    enc = encoding.lower()
    if enc not in RAW_ENCODINGS:
        raise StreamError(f"image on {topic} has unsupported encoding {encoding!r}; supported: "
                          f"{', '.join(sorted(RAW_ENCODINGS))}")
    channels, dtype, model = RAW_ENCODINGS[enc]
    itemsize = np.dtype(dtype).itemsize
    row_bytes = width * channels * itemsize
    if step < row_bytes or data.size < step * height:
        raise StreamError(f"image on {topic} at t={t_ns} ns holds {data.size} bytes, "
                          f"too few for {width}x{height} {encoding} (step {step})")
    rows = np.asarray(data[: step * height]).reshape(height, step)[:, :row_bytes]
    if itemsize == 2:
        order = ">" if is_bigendian else "<"
        pixels: npt.NDArray[np.generic] = (
            np.ascontiguousarray(rows).view(f"{order}u2").astype(np.uint16).reshape(height, width)
        )
    else:
        pixels = rows.reshape(height, width, channels) if channels > 1 else rows
        if enc.startswith("bgr"):
            order_idx = [2, 1, 0, 3] if channels == 4 else [2, 1, 0]
            pixels = pixels[..., order_idx]
        pixels = np.ascontiguousarray(pixels)
    return ImageFrame(t_ns=t_ns, topic=topic, pixels=pixels, color_model=model)


def parse_compressed_format(fmt: str) -> tuple[str, str]:
    """Split a CompressedImage ``format`` string into (raw encoding, codec).

    ``"rgb8; jpeg compressed bgr8"`` -> ("rgb8", "jpeg"); ``"jpeg"`` -> ("", "jpeg");
    ``"16UC1; compressedDepth"`` -> ("16uc1", "compresseddepth"); ``"qoi; rgb8"`` -> ("rgb8", "qoi").
    """
    text = fmt.strip().lower()
    if ";" not in text:
        return "", text.split()[0] if text else ""
    left, right = (part.strip() for part in text.split(";", 1))
    if left in {"jpeg", "jpg", "png", "qoi"}:  # "qoi; rgb8" puts the codec first
        return right.split()[0] if right else "", left
    codec = right.split()[0] if right else ""
    return left, codec


def decode_compressed_image(*, data: npt.NDArray[np.uint8] | bytes, fmt: str, t_ns: int,
                            topic: str) -> ImageFrame:
    """A ``sensor_msgs/CompressedImage`` to an ImageFrame.

    JPEG and PNG bytes are passed through (media type from the bytes' magic number, so a
    wrong ``format`` string does no harm); ``compressedDepth`` is decoded to uint16 depth;
    QOI is decoded to (H, W, 3) RGB or (H, W, 4) RGBA uint8 pixels.
    """
    raw = bytes(data)
    encoding, codec = parse_compressed_format(fmt)
    if codec == "compresseddepth":
        return _decode_compressed_depth(raw, encoding, t_ns, topic)
    if raw.startswith(JPEG_MAGIC):
        return ImageFrame(t_ns=t_ns, topic=topic, encoded=raw, media_type="image/jpeg")
    if raw.startswith(PNG_MAGIC):
        return ImageFrame(t_ns=t_ns, topic=topic, encoded=raw, media_type="image/png")
    if raw.startswith(_QOI_MAGIC):
        return _decode_qoi(raw, t_ns, topic)
    raise StreamError(f"compressed image on {topic} has format {fmt!r} and is neither JPEG, "
                      "PNG nor QOI; not supported")


def _decode_qoi(raw: bytes, t_ns: int, topic: str) -> ImageFrame:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(raw), formats=["QOI"]) as img:
            img.load()
            model = "RGBA" if img.mode == "RGBA" else "RGB"
            pixels = np.asarray(img.convert(model), dtype=np.uint8)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as err:
        why = "not a readable QOI image" if isinstance(err, UnidentifiedImageError) else str(err)
        raise StreamError(f"QOI image on {topic} at t={t_ns} ns cannot be decoded ({why}; "
                          "Pillow >= 9.5 reads QOI)") from err
    return ImageFrame(t_ns=t_ns, topic=topic, pixels=np.ascontiguousarray(pixels),
                      color_model=model)


def _decode_compressed_depth(raw: bytes, encoding: str, t_ns: int, topic: str) -> ImageFrame:
    # image_transport's compressedDepth: int32 format, float32 depthQuantA, depthQuantB, then PNG.
    from PIL import Image

    if len(raw) < 12 or not raw[12:].startswith(PNG_MAGIC):
        raise StreamError(f"compressedDepth image on {topic} at t={t_ns} ns has no PNG after "
                          "its 12-byte header")
    _, quant_a, quant_b = struct.unpack("<iff", raw[:12])
    with Image.open(io.BytesIO(raw[12:])) as img:
        values = np.asarray(img)
    if encoding.startswith("32fc1"):
        # Stored as quantised inverse depth: depth = A / (v - B); 0 means no reading.
        v = values.astype(np.float32)
        depth_m = np.where(v > 0, quant_a / np.maximum(v - quant_b, 1e-6), 0.0)
        pixels = (depth_m * 1000.0).astype(np.uint16)
    else:
        pixels = values.astype(np.uint16)
    return ImageFrame(t_ns=t_ns, topic=topic, pixels=pixels, color_model="depth")

"""Turning an ImageFrame (encoded or decoded) into RGB pixels or JPEG bytes."""

from __future__ import annotations

import io

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import StreamError
from contact_viewer.streams.types import ImageFrame


def _pixels_8bit(frame: ImageFrame) -> npt.NDArray[np.uint8]:
    if frame.pixels is None:
        raise StreamError(f"frame at {frame.t_ns} ns on {frame.topic} holds no picture")
    px = np.asarray(frame.pixels)
    if px.dtype == np.uint16:  # depth / mono16: keep the high byte for a picture
        px = (px >> 8).astype(np.uint8)
    return np.ascontiguousarray(px, dtype=np.uint8)


def frame_rgb(frame: ImageFrame) -> npt.NDArray[np.uint8]:
    """A camera frame as (H, W, 3) uint8 RGB (JPEG / PNG decoded, mono repeated, depth >> 8)."""
    if frame.encoded is not None:
        from PIL import Image

        with Image.open(io.BytesIO(frame.encoded)) as img:
            return np.asarray(img.convert("RGB"), dtype=np.uint8)
    px = _pixels_8bit(frame)
    if px.ndim == 2:
        px = np.repeat(px[:, :, None], 3, axis=2)
    return np.ascontiguousarray(px[:, :, :3])


def frame_jpeg(frame: ImageFrame, quality: int = 85) -> bytes:
    """A camera frame as JPEG bytes; a frame that already is a JPEG is returned unchanged.

    PIL releases the GIL while encoding, so worker threads run this in parallel.
    """
    from PIL import Image

    if frame.encoded is not None and frame.media_type == "image/jpeg":
        return bytes(frame.encoded)
    if frame.encoded is not None:
        with Image.open(io.BytesIO(frame.encoded)) as img:
            image = img.convert("RGB") if img.mode not in ("RGB", "L") else img.copy()
    else:
        px = _pixels_8bit(frame)
        if px.ndim == 3 and px.shape[2] == 4:
            px = np.ascontiguousarray(px[:, :, :3])
        image = Image.fromarray(px)
    buf = io.BytesIO()
    image.save(buf, format="JPEG", quality=quality)
    return buf.getvalue()

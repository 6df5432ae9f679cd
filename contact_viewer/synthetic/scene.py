"""Synthetic orchard camera pictures: sky, foliage, the contacted object and the probe tip.

:class:`SceneRenderer` draws everything that does not change once per bag (the background
and, lazily, the object at each of :data:`LEVELS` distances); a frame is then a crop (camera
sway) of a cached picture plus the probe tip pasted on top, well under a millisecond at
640x480. :func:`render_frame` is the stateless front door, caching one renderer per
(label, width, height).
"""

from __future__ import annotations

import io
import math
from functools import lru_cache
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

__all__ = ["LEVELS", "SceneRenderer", "compress_frame", "image_payload", "render_frame", "to_mono8"]

RGBArray = npt.NDArray[np.uint8]

#: Number of distinct object distances between contact_level 0 and 1.
LEVELS: Final = 16

_LABELS: Final = ("leaf", "twig", "trunk")


def to_mono8(rgb: RGBArray) -> RGBArray:
    """Luminance of an (H, W, 3) uint8 RGB picture, (H, W) uint8: (77 R + 150 G + 29 B) >> 8."""
    acc = rgb[..., 0].astype(np.uint16) * 77
    acc += rgb[..., 1].astype(np.uint16) * 150
    acc += rgb[..., 2].astype(np.uint16) * 29
    return (acc >> 8).astype(np.uint8)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell: int) -> npt.NDArray[np.float32]:
    """Value noise in [0, 1] of shape (h, w) with features about ``cell`` pixels wide."""
    small = rng.random((max(2, h // cell + 2), max(2, w // cell + 2))).astype(np.float32)
    img = Image.fromarray(small, mode="F").resize((w, h), Image.Resampling.BICUBIC)
    return np.clip(np.asarray(img, dtype=np.float32), 0.0, 1.0)


def _background(rng: np.random.Generator, h: int, w: int) -> RGBArray:
    """Sky at the top, foliage and background trunks in the middle, grass at the bottom."""
    y = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None]
    x = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :]
    n_big = _smooth_noise(rng, h, w, max(4, w // 10))
    n_fine = _smooth_noise(rng, h, w, max(2, w // 80))
    sky = np.stack([135 + 75 * y + 0 * x, 185 + 40 * y + 0 * x, 235 + 5 * y + 0 * x], axis=-1)
    foliage = np.stack(
        [25 + 45 * n_fine + 15 * n_big, 60 + 70 * n_big + 50 * n_fine, 20 + 30 * n_fine], axis=-1
    )
    horizon = 0.22 + 0.12 * _smooth_noise(rng, 1, w, max(4, w // 8))[0][None, :]
    img = np.where((y > horizon + 0.04 * (n_fine - 0.5))[..., None], foliage, sky)
    # Dim background trunks between the foliage.
    for cx in rng.uniform(0.05, 0.95, size=4):
        half = rng.uniform(0.012, 0.03)
        band = (np.abs(x - cx) < half) & (y > horizon + 0.1)
        img = np.where(
            band[..., None], np.array([70.0, 55.0, 40.0]) * (0.7 + 0.5 * n_fine[..., None]), img
        )
    grass = np.stack([60 + 40 * n_fine, 90 + 50 * n_fine, 30 + 20 * n_big], axis=-1)
    img = np.where((y > 0.86 + 0.03 * (n_big - 0.5))[..., None], grass, img)
    return np.clip(img, 0, 255).astype(np.uint8)


def _leaf_polygon(
    cx: float, cy: float, length: float, width: float, angle: float
) -> list[tuple[float, float]]:
    s = np.linspace(0.0, 1.0, 24)
    half = 0.5 * width * np.sin(np.pi * s) ** 0.8
    along = np.concatenate([s, s[::-1]]) * length
    across = np.concatenate([half, -half[::-1]])
    ca, sa = np.cos(angle), np.sin(angle)
    xs = cx + along * ca - across * sa
    ys = cy + along * sa + across * ca
    return list(zip(xs.tolist(), ys.tolist(), strict=True))


def _object_sprite(label: str, rng: np.random.Generator, h: int, w: int) -> npt.NDArray[np.uint8]:
    """The object at contact distance, as an (h, w, 4) RGBA picture centred in the frame."""
    if label == "trunk":
        y = np.arange(h, dtype=np.float32)[:, None]
        x = np.arange(w, dtype=np.float32)[None, :]
        axis_x = 0.5 * w + 0.03 * w * np.sin(y / h * 3.0)
        half = 0.2 * w * (1.0 + 0.1 * y / h)
        u = (x - axis_x) / half
        inside = np.abs(u) < 1.0
        shade = np.sqrt(np.clip(1.0 - u * u, 0.0, 1.0))
        streak = _smooth_noise(rng, max(2, h // 12), w, max(2, w // 60))
        streak_img = Image.fromarray(streak, mode="F").resize((w, h), Image.Resampling.BILINEAR)
        bark = np.asarray(streak_img, dtype=np.float32) * 0.6 + 0.5 * _smooth_noise(
            rng, h, w, max(2, w // 40)
        )
        tone = (0.35 + 0.65 * shade) * (0.55 + 0.6 * bark)
        rgb = np.stack([120 * tone, 85 * tone, 55 * tone], axis=-1)
        alpha = np.where(inside, 255, 0)
        out = np.concatenate([np.clip(rgb, 0, 255), alpha[..., None]], axis=-1)
        return out.astype(np.uint8)
    img = Image.new("RGBA", (w, h), (0, 0, 0, 0))
    draw = ImageDraw.Draw(img)
    cx, cy = 0.5 * w, 0.6 * h  # the probe tip sits at about 0.62 h
    if label == "leaf":
        draw.line(
            [(cx, cy + 0.05 * h), (cx - 0.05 * w, cy + 0.35 * h)],
            fill=(70, 90, 40, 255),
            width=max(1, w // 160),
        )
        for i in range(7):
            angle = float(-np.pi / 2 + (i - 3) * 0.45 + rng.normal(0, 0.1))
            length = float(0.28 * h * rng.uniform(0.8, 1.1))
            green = (
                int(rng.uniform(70, 120)),
                int(rng.uniform(150, 200)),
                int(rng.uniform(40, 80)),
            )
            draw.polygon(_leaf_polygon(cx, cy, length, 0.4 * length, angle), fill=(*green, 255))
            tip = (cx + length * float(np.cos(angle)), cy + length * float(np.sin(angle)))
            draw.line([(cx, cy), tip], fill=(50, 110, 35, 255), width=max(1, w // 320))
    elif label == "twig":
        brown = (105, 75, 45, 255)
        pts = [
            (0.05 * w, 0.4 * h),
            (0.3 * w, 0.5 * h),
            (0.5 * w, 0.6 * h),
            (0.75 * w, 0.68 * h),
            (0.98 * w, 0.72 * h),
        ]
        draw.line(pts, fill=brown, width=max(2, w // 70), joint="curve")
        draw.line([(0.3 * w, 0.5 * h), (0.38 * w, 0.32 * h)], fill=brown, width=max(1, w // 140))
        draw.line([(0.75 * w, 0.68 * h), (0.82 * w, 0.85 * h)], fill=brown, width=max(1, w // 140))
        for px, py, a in ((0.38 * w, 0.32 * h, -1.9), (0.82 * w, 0.85 * h, 1.2)):
            draw.polygon(_leaf_polygon(px, py, 0.12 * h, 0.05 * h, a), fill=(90, 160, 60, 255))
    else:
        msg = f"label={label!r} must be one of {_LABELS}"
        raise ValueError(msg)
    return np.asarray(img, dtype=np.uint8)


def _probe(h: int, w: int) -> tuple[slice, slice, RGBArray, npt.NDArray[np.bool_]]:
    """The probe rod and contact-mic tip: its box in the frame, its pixels and its mask."""
    half = max(2, w // 45)
    top = int(0.62 * h)
    x0, x1 = w // 2 - 2 * half, w // 2 + 2 * half
    ys = np.arange(top, h, dtype=np.float32)[:, None]
    xs = np.arange(x0, x1, dtype=np.float32)[None, :]
    u = (xs - w / 2) / half
    rod = (np.abs(u) < 1.0) & (ys > top + 1.5 * half)
    tip = ((xs - w / 2) ** 2 + (ys - top - 1.5 * half) ** 2) < (1.6 * half) ** 2
    shade = np.clip(1.0 - u * u, 0.0, 1.0) ** 0.5
    metal = np.stack([90 + 130 * shade, 95 + 130 * shade, 100 + 135 * shade], axis=-1)
    metal = np.broadcast_to(metal, (ys.size, xs.size, 3)).copy()
    metal[tip] = (25, 25, 30)
    mask = rod | tip
    return slice(top, h), slice(x0, x1), np.clip(metal, 0, 255).astype(np.uint8), mask


class SceneRenderer:
    """Renders the frames of one bag: fixed background and object, varying distance and sway.

    Args:
        label: ``"leaf"``, ``"twig"`` or ``"trunk"``.
        width: frame width in pixels.
        height: frame height in pixels.
        seed: seed of the background and object drawing.
    """

    def __init__(self, label: str, width: int, height: int, *, seed: int = 0) -> None:
        if label not in _LABELS:
            msg = f"label={label!r} must be one of {_LABELS}"
            raise ValueError(msg)
        if width < 16 or height < 16:
            msg = f"width={width}, height={height} must both be at least 16 pixels"
            raise ValueError(msg)
        self.label = label
        self.width = width
        self.height = height
        self._margin = max(2, width // 80)
        rng = np.random.default_rng([seed, _LABELS.index(label), width, height])
        m = self._margin
        self._base = _background(rng, height + 2 * m, width + 2 * m)
        self._sprite = _object_sprite(label, rng, height, width)
        self._levels: dict[int, RGBArray] = {}
        self._probe = _probe(height, width)

    def _composite(self, level: int) -> RGBArray:
        """The background with the object at distance bucket ``level`` (cached)."""
        cached = self._levels.get(level)
        if cached is not None:
            return cached
        frac = level / (LEVELS - 1)
        scale = 0.35 + 0.65 * frac
        sw = max(1, round(self.width * scale))
        sh = self.height if self.label == "trunk" else max(1, round(self.height * scale))
        sprite = np.asarray(
            Image.fromarray(self._sprite, mode="RGBA").resize((sw, sh), Image.Resampling.BILINEAR)
        )
        out = self._base.copy()
        m = self._margin
        y0 = m + (self.height - sh) // 2
        x0 = m + (self.width - sw) // 2
        region = out[y0 : y0 + sh, x0 : x0 + sw].astype(np.float32)
        alpha = sprite[..., 3:4].astype(np.float32) / 255.0
        # Farther objects are slightly hazier (blend towards a pale haze colour).
        haze = 0.3 * (1.0 - frac)
        color = sprite[..., :3].astype(np.float32) * (1.0 - haze) + np.float32(180.0 * haze)
        region = region * (1.0 - alpha) + color * alpha
        out[y0 : y0 + sh, x0 : x0 + sw] = np.clip(region + 0.5, 0, 255).astype(np.uint8)
        self._levels[level] = out
        return out

    def render(self, contact_level: float, t_s: float, rng: np.random.Generator) -> RGBArray:
        """One frame, (height, width, 3) uint8 RGB.

        Args:
            contact_level: 0 = object far away, 1 = probe pressed on it; clipped to [0, 1].
            t_s: time in seconds (drives a slow camera sway).
            rng: random generator for a +-1 pixel camera jitter.
        """
        level = round(max(0.0, min(1.0, float(contact_level))) * (LEVELS - 1))
        comp = self._composite(level)
        m = self._margin
        jx, jy = rng.integers(-1, 2, size=2).tolist()
        dx = max(-m, min(m, round(0.6 * m * math.sin(2 * math.pi * 0.23 * t_s)) + jx))
        dy = max(-m, min(m, round(0.6 * m * math.cos(2 * math.pi * 0.17 * t_s)) + jy))
        frame = comp[m + dy : m + dy + self.height, m + dx : m + dx + self.width].copy()
        ys, xs, pixels, mask = self._probe
        np.copyto(frame[ys, xs], pixels, where=mask[..., None])
        return frame


@lru_cache(maxsize=8)
def _renderer(label: str, width: int, height: int) -> SceneRenderer:
    return SceneRenderer(label, width, height, seed=0)


def render_frame(
    label: str,
    contact_level: float,
    t_s: float,
    width: int,
    height: int,
    rng: np.random.Generator,
) -> RGBArray:
    """One orchard camera frame of class ``label``, (height, width, 3) uint8 RGB.

    Args:
        label: ``"leaf"``, ``"twig"`` or ``"trunk"``.
        contact_level: 0 (object far) to 1 (in contact); the object grows as it rises.
        t_s: time in seconds (camera sway).
        width: frame width in pixels.
        height: frame height in pixels.
        rng: random generator (camera jitter).

    The background is drawn once per (label, width, height) with seed 0 and cached; use
    :class:`SceneRenderer` for a per-bag seed.
    """
    return _renderer(label, width, height).render(contact_level, t_s, rng)


def image_payload(
    frame: npt.NDArray[np.uint8], encoding: str
) -> tuple[npt.NDArray[np.uint8], int]:
    """Flat uint8 data and step (bytes a row) of a raw image in ``encoding``."""
    h, w = frame.shape[:2]
    if encoding == "rgb8":
        pix: npt.NDArray[Any] = frame
    elif encoding == "bgr8":
        pix = np.ascontiguousarray(frame[..., ::-1])
    elif encoding in ("rgba8", "bgra8"):
        pix = np.empty((h, w, 4), dtype=np.uint8)
        pix[..., :3] = frame if encoding == "rgba8" else frame[..., ::-1]
        pix[..., 3] = 255
    elif encoding == "mono8":
        pix = to_mono8(frame)
    else:  # mono16, little-endian
        pix = (to_mono8(frame).astype("<u2") * 257).astype("<u2")
    flat = np.ascontiguousarray(pix).reshape(-1).view(np.uint8)
    return flat, flat.size // h


def compress_frame(frame: npt.NDArray[np.uint8], encoding: str) -> npt.NDArray[np.uint8]:
    """The JPEG (quality 90) or PNG bytes of an (H, W, 3) RGB frame, for a CompressedImage."""
    buf = io.BytesIO()
    if encoding == "jpeg":
        Image.fromarray(frame).save(buf, format="JPEG", quality=90)
    else:
        Image.fromarray(frame).save(buf, format="PNG", compress_level=1)
    return np.frombuffer(buf.getbuffer(), dtype=np.uint8)

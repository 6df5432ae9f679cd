"""A plain-dict summary of a read bag (``contact-viewer info``, the viewer's info panel)."""

from __future__ import annotations

from typing import Any

import numpy as np

from contact_viewer.streams.types import BagData
from contact_viewer.units import NS_PER_S


def _rate(times_ns: np.ndarray) -> float:
    if times_ns.size < 2:
        return 0.0
    span = (int(times_ns[-1]) - int(times_ns[0])) / NS_PER_S
    return (times_ns.size - 1) / span if span > 0 else 0.0


def bag_summary(data: BagData, label: str | None) -> dict[str, Any]:
    """Topics, roles, decoded audio format, image and wrench counts and rates, warnings.

    Keys: ``path``, ``duration_s``, ``start_ns``, ``topics``, ``roles``, ``audio``, ``images``,
    ``wrench``, ``label``, ``warnings``. Rates in Hz, durations in seconds.
    """
    audio = data.audio
    return {
        "path": str(data.path),
        "duration_s": round(data.duration_s, 6),
        "start_ns": data.start_ns,
        "topics": [t.to_dict() for t in data.topics],
        "roles": data.roles.to_dict() if data.roles else {},
        "audio": None if audio is None else {
            "topic": audio.topic,
            "sample_rate": audio.sample_rate,
            "channels": audio.channels,
            "format": audio.format,
            "duration_s": round(audio.duration_s, 6),
            "samples": audio.n_samples,
            "offset_s": round(data.audio_offset_s, 6),
            "recorder": audio.recorder,
            "clock": audio.time_source,
            "stamp": audio.stamp,
        },
        "images": {"topic": data.image_topic, "count": int(data.image_times_ns.size),
                   "rate_hz": round(_rate(data.image_times_ns), 3)},
        "wrench": {"topic": data.wrench.topic if data.wrench else None,
                   "count": int(data.wrench.t_ns.size) if data.wrench else 0,
                   "rate_hz": round(_rate(data.wrench.t_ns), 3) if data.wrench else 0.0},
        "label": label,
        "warnings": list(data.warnings),
    }


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as aligned plain text for a terminal."""
    lines = [f"bag       {summary['path']}",
             f"duration  {summary['duration_s']:.3f} s",
             f"label     {summary['label']}", "", "topics:"]
    width = max((len(t["topic"]) for t in summary["topics"]), default=5)
    for t in summary["topics"]:
        lines.append(f"  {t['topic']:<{width}}  {t['type']:<38} {t['count']:>7}  "
                     f"{t['rate_hz']:>9.2f} Hz")
    roles = summary["roles"]
    lines += ["", "roles:"] + [f"  {k:<10} {v}" for k, v in roles.items()]
    audio = summary["audio"]
    if audio:
        lines += ["", f"audio     {audio['format']}, {audio['sample_rate']} Hz, "
                      f"{audio['channels']} ch from {audio['recorder']} ({audio['clock']} "
                      f"clock, a message's time marks its block's {audio['stamp']}), "
                      f"{audio['samples']} samples = "
                      f"{audio['duration_s']:.3f} s, first sample at {audio['offset_s']:+.3f} s "
                      "(seconds from the bag's first message, as every time printed)"]
    else:
        lines += ["", "audio     none"]
    img, wr = summary["images"], summary["wrench"]
    lines.append(f"images    {img['count']} frames at {img['rate_hz']:.2f} Hz ({img['topic']})")
    lines.append(f"wrench    {wr['count']} samples at {wr['rate_hz']:.2f} Hz ({wr['topic']})")
    if summary["warnings"]:
        lines += ["", "warnings:"] + [f"  - {w}" for w in summary["warnings"]]
    return "\n".join(lines)

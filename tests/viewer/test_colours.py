"""Every colour a recording holds is readable on the viewer's dark and light themes.

The colours are read back from real recordings (``contact-viewer BAG --save``, with a model,
and ``contact-viewer tune --save`` after a change, so the previous generation is there too),
every ``...:colors`` component of every entity, not taken from the constants: each must have a
relative luminance (WCAG 2: linearised sRGB, 0.2126 R + 0.7152 G + 0.0722 B) between
:data:`LOW` and :data:`HIGH` (near-black vanishes on the dark theme, near-white on the light one).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from command_bags import probe_spec
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.synthetic import BagTruth, write_bag

CLI = [str(Path(sys.executable).with_name("contact-viewer"))]
AUDIO_FLAGS = ["--audio-rate", "22050", "--audio-channels", "1", "--audio-format", "S16LE"]
LOW, HIGH = 0.08, 0.8


def relative_luminance(rgba: int) -> float:
    """WCAG relative luminance of a Rerun colour (``0xRRGGBBAA``), alpha ignored."""
    channels = np.asarray([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255]) / 255.0
    linear = np.where(channels <= 0.04045, channels / 12.92, ((channels + 0.055) / 1.055) ** 2.4)
    return float(linear @ np.asarray([0.2126, 0.7152, 0.0722]))


def logged_colours(rrd: Path) -> dict[str, set[int]]:
    """Entity -> every colour its ``...:colors`` components hold."""
    out: dict[str, set[int]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if not name.endswith(":colors"):
                continue
            for row in batch.column(name).to_pylist():
                for value in row or []:
                    out.setdefault(str(chunk.entity_path), set()).add(int(value))
    return out


def _run(argv: list[str], stdin: str | None = None) -> None:
    proc = subprocess.run([*CLI, *argv], input=stdin, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("colours") / "colours_twig1.bag", probe_spec("twig"))


def test_relative_luminance_of_known_colours() -> None:
    assert relative_luminance(0xFFFFFFFF) == pytest.approx(1.0)
    assert relative_luminance(0x000000FF) == pytest.approx(0.0)
    assert relative_luminance(0x808080FF) == pytest.approx(0.2159, abs=1e-3)  # WCAG's mid grey


def test_every_colour_of_the_view_and_the_tune_recordings_is_readable_on_both_themes(
        bag: BagTruth, tmp_path: Path) -> None:
    view = tmp_path / "view.rrd"
    _run([str(bag.path), *AUDIO_FLAGS, "--save", str(view)])
    tune = tmp_path / "tune.rrd"
    _run(["tune", str(bag.path), *AUDIO_FLAGS, "--labels-dir", str(tmp_path / "labels"),
          "--save", str(tune)],
         stdin="set beta_factor 0.6\nset smoothing 0.03\ngoto 3.0\nsplit\nrelabel leaf\nquit\n")
    colours = logged_colours(view)
    tuned = logged_colours(tune)
    # the colours of every kind of thing shown: series, thresholds, lanes, the mel's marks
    assert {paths.AUDIO_ENVELOPE, paths.AUDIO_ENVELOPE_DB, paths.AUDIO_T_CONTACT,
            paths.FORCE_MAGNITUDE, paths.SEGMENTS_AUTO, paths.MEL_FULL_CURSOR} <= set(colours)
    assert any(e.startswith(paths.TUNE_THRESHOLDS_ROOT) for e in tuned)
    assert paths.envelope(0.03) in tuned  # E(t) of another smoothing window
    bad = sorted(f"{entity}: #{c:08x} luminance {relative_luminance(c):.3f}"
                 for entity, cs in [*colours.items(), *tuned.items()] for c in cs
                 if not LOW <= relative_luminance(c) <= HIGH)
    assert not bad, bad

"""``commands.dataset.export_dataset`` as a script calls it: windows of the planted contacts
with the camera frame nearest each centre, a folder holding no bag named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from command_bags import CONTACTS

from contact_viewer.commands.dataset import DatasetCommandSettings, export_dataset
from contact_viewer.commands.settings import BagSettings
from contact_viewer.segments.classes import AMBIENT
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S

pytestmark = pytest.mark.usefixtures("isolated")


def test_export_dataset_cuts_the_planted_contacts(probe_bag: BagTruth, tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    out = tmp_path / "dataset"
    result = export_dataset([probe_bag.path, empty], DatasetCommandSettings(
        out=out, session=BagSettings(labels_dir=tmp_path / "labels")))
    assert result.manifest == out / "dataset.csv" and result.manifest.is_file()
    assert [(p, code) for p, _message, code in result.errors] == [(empty, 2)]
    contact = [r for r in result.rows if r.category != AMBIENT]
    assert contact and {r.category for r in contact} == {probe_bag.label}
    for r in contact:  # majority rule: at least half of the window in a planted contact
        inside = max(min(r.t_end_s, b) - max(r.t_start_s, a) for a, b in CONTACTS)
        assert inside >= (r.t_end_s - r.t_start_s) / 2 - 0.05, (r.t_start_s, r.t_end_s)
        assert (out / r.audio_file).is_file() and (out / r.image_file).is_file()
        centre_ns = probe_bag.start_ns + round((r.t_start_s + r.t_end_s) / 2 * NS_PER_S)
        nearest = probe_bag.image_times_ns[np.argmin(np.abs(probe_bag.image_times_ns - centre_ns))]
        assert r.frame_ns == nearest

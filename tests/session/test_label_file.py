"""A label file records the reading of the audio it was made from, and is checked against it.

Real bags written the way recorders write them (no AudioInfo, 4096-sample buffers received
when full, plus latency), read with wrong and right options; expectations come from what the
generator planted (sample count, rate, channels, contacts), not from the code under test.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.errors import ConfigError, LabelFileError
from contact_viewer.labels.edits import EditSession
from contact_viewer.labels.schema import SCHEMA_VERSION, LabelFile
from contact_viewer.labels.store import label_path, load_labels, save_labels
from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.session.label_file import check_labels, labels_from_analysis, reading_of
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

RIGHT = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="F32LE")
WRONG = ReadOptions(force_reading=True)  # the defaults (S16LE, 22050 Hz, mono), forced
TOLERANCE_S = 0.15
MANUAL = Segment(0.2, 1.5, True, "twig", "manual")


@pytest.fixture(scope="module")
def truth(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """44.1 kHz stereo F32LE, no AudioInfo, 4096-sample buffers received at their end + 3 ms."""
    spec = BagSpec(label="leaf", sample_rate=44100, channels=2, audio_format="F32LE",
                   audio_info=False, samples_per_message=4096, audio_receive="end",
                   audio_latency_ns=3_000_000, duration_s=8.0, contacts=((2.0, 4.0), (5.5, 7.0)),
                   width=64, height=48, fps=10.0, seed=11)
    return write_bag(tmp_path_factory.mktemp("reading") / "probe_leaf3.bag", spec)


def _doc(truth: BagTruth, read: ReadOptions, *, manual: bool) -> tuple[LabelFile, Any]:
    data = read_bag(truth.path, read)
    settings = AnalysisSettings()
    doc = labels_from_analysis(truth.path, fingerprint(truth.path), analyze(data, settings),
                               settings, data)
    if manual:
        session = EditSession(doc, user="ana")
        for seg in doc.segments:  # make room: a person drew a twig at 0.2-1.5 s
            if seg.start_s < MANUAL.end_s and MANUAL.start_s < seg.end_s:
                session.apply("delete", t=seg.start_s)
        session.apply("add", start_s=MANUAL.start_s, end_s=MANUAL.end_s, label=MANUAL.label)
        doc = session.doc
    return doc, data


def test_the_reading_is_what_the_reader_used(truth: BagTruth) -> None:
    wrong, _ = _doc(truth, WRONG, manual=False)
    right, _ = _doc(truth, RIGHT, manual=False)
    assert wrong.reading is not None and right.reading is not None
    n_bytes = truth.n_audio_samples * truth.channels * 4
    assert (wrong.reading.format, wrong.reading.sample_rate_hz, wrong.reading.channels) == (
        "S16LE", 22050, 1)
    assert wrong.reading.duration_s == pytest.approx(n_bytes / 2 / 22050, abs=1e-6)
    assert (right.reading.format, right.reading.sample_rate_hz, right.reading.channels) == (
        "F32LE", 44100, 2)
    assert right.reading.duration_s == pytest.approx(truth.n_audio_samples / 44100, abs=1e-6)
    # The first sample, within the transport latency the reader cannot see.
    assert right.reading.audio_offset_s == pytest.approx(
        (truth.audio_t0_ns - truth.start_ns) / 1e9, abs=truth.spec.audio_latency_ns / 1e9 + 1e-4)
    assert right.reading.clock == "receive" and right.reading.stamp == "end"
    assert right.reading.denoise == "off" and right.reading.noise_ref is None
    assert right.reading.audio_topic == "/audio"
    # The file carries it, and it survives a save and a load.
    path = label_path(truth.path)
    save_labels(path, right)
    assert json.loads(path.read_text())["reading"]["sample_rate_hz"] == 44100
    loaded = load_labels(path, expected_fingerprint=None)
    assert loaded == right and loaded is not None and loaded.reading == right.reading
    path.unlink()


def test_another_reading_recomputes_auto_and_keeps_manual(truth: BagTruth, tmp_path: Path
                                                         ) -> None:
    stored, _ = _doc(truth, WRONG, manual=True)
    data = read_bag(truth.path, RIGHT)
    checked = check_labels(tmp_path / "x.contact.json", stored, data, AnalysisSettings())
    assert checked.status == "changed" and checked.recomputed
    assert {"format S16LE -> F32LE", "rate 22050 -> 44100 Hz", "channels 1 -> 2"} <= set(
        checked.changes)
    assert len(checked.warnings) == 1
    warning = checked.warnings[0]
    assert str(tmp_path / "x.contact.json") in warning and "rate 22050 -> 44100 Hz" in warning
    assert "1 manual" in warning
    assert [s for s in checked.segments if s.source == "manual"] == [MANUAL]
    contacts = [(s.start_s, s.end_s) for s in checked.segments
                if s.source == "auto" and s.contact]
    assert len(contacts) == len(truth.contacts_s)
    for (s, e), (start, end) in zip(truth.contacts_s, contacts, strict=True):
        assert abs(start - s) < TOLERANCE_S and abs(end - e) < TOLERANCE_S
    assert checked.doc.reading == reading_of(data)
    assert checked.stored is stored  # nothing written, the stored document unchanged
    edit = checked.doc.history[-1]
    assert edit.op == "replace_auto" and edit.args["reason"] == "reading"
    # The recomputed document now matches this reading.
    again = check_labels(tmp_path / "x.contact.json", checked.doc, data, AnalysisSettings())
    assert again.status == "same" and again.doc is checked.doc and not again.warnings


def test_the_same_reading_is_used_as_it_is(truth: BagTruth, tmp_path: Path) -> None:
    stored, data = _doc(truth, RIGHT, manual=True)
    checked = check_labels(tmp_path / "x.contact.json", stored, data, AnalysisSettings())
    assert checked.status == "same" and checked.doc is stored and not checked.warnings


def test_denoise_mode_and_reference_are_part_of_the_reading(truth: BagTruth, tmp_path: Path
                                                            ) -> None:
    import numpy as np
    import soundfile

    ref = tmp_path / "humming.wav"
    soundfile.write(str(ref), np.random.default_rng(0).normal(0, 0.01, 44100), 44100)
    stored, data = _doc(truth, RIGHT, manual=False)
    denoised = AnalysisSettings(noise_ref=ref)
    reading = reading_of(data, denoised)
    assert reading is not None and reading.noise_ref is not None
    assert reading.noise_ref == {
        "name": "humming.wav",
        "blake2b": hashlib.blake2b(ref.read_bytes(), digest_size=16).hexdigest()}
    assert reading.denoise != "off"
    checked = check_labels(tmp_path / "x.contact.json", stored, data, denoised)
    assert checked.status == "changed"
    assert any(c.startswith("denoise off -> ") for c in checked.changes)
    gone = tmp_path / "gone.wav"
    with pytest.raises(ConfigError, match="noise reference cannot be read") as err:
        reading_of(data, AnalysisSettings(noise_ref=gone))
    assert err.value.path == gone


def _schema1_text(doc: LabelFile) -> str:
    data = doc.to_dict()
    del data["reading"], data["review"]  # schema 1 had neither
    data["schema_version"] = 1
    return json.dumps(data)


def test_a_schema1_file_loads_and_is_not_recomputed(truth: BagTruth, tmp_path: Path) -> None:
    made, _ = _doc(truth, WRONG, manual=True)
    path = tmp_path / "old.contact.json"
    path.write_text(_schema1_text(made))
    old = load_labels(path, expected_fingerprint=None)
    assert old is not None and old.reading is None and old.schema_version == SCHEMA_VERSION
    assert old.segments == made.segments
    checked = check_labels(path, old, read_bag(truth.path, RIGHT), AnalysisSettings())
    assert checked.status == "unknown" and checked.doc is old
    assert checked.segments == made.segments  # manual and auto kept as they are
    cannot = [w for w in checked.warnings if "records no reading" in w]
    assert len(cannot) == 1 and str(path) in cannot[0]
    # Saved again, it is written in the current schema with the reading unknown.
    save_labels(path, old)
    written = json.loads(path.read_text())
    assert written["schema_version"] == SCHEMA_VERSION and written["reading"] is None


def test_intervals_outside_the_decoded_audio_are_named(truth: BagTruth, tmp_path: Path) -> None:
    made, _ = _doc(truth, RIGHT, manual=False)
    far = made.replace(reading=None, segments=(Segment(20.0, 30.0, True, "leaf"),
                                               Segment(30.0, 60.0, False, "ambient")))
    checked = check_labels(tmp_path / "x.contact.json", far, read_bag(truth.path, RIGHT))
    assert any("2 of its 2 intervals lie outside the decoded audio" in w
               for w in checked.warnings)


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"sample_rate_hz": 0}, "sample_rate_hz"),
        ({"channels": 1.5}, "channels"),
        ({"format": ""}, "format"),
        ({"stamp": "middle"}, "stamp"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"noise_ref": {"name": "x.wav"}}, "noise_ref"),
        ({"extra": 1}, "keys"),
    ],
)
def test_an_invalid_reading_is_named(truth: BagTruth, changes: dict[str, Any],
                                     needle: str) -> None:
    made, _ = _doc(truth, RIGHT, manual=False)
    data = json.loads(made.to_json())
    data["reading"].update(changes)
    with pytest.raises(LabelFileError, match=needle) as info:
        LabelFile.from_json(json.dumps(data), "x.contact.json")
    assert "x.contact.json" in str(info.value)

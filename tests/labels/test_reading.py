"""The reading a label file records (contact_viewer.labels.reading): validated on
construction, rounded to the file's microsecond, compared phrase by phrase."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.reading import Reading

FIELDS: dict[str, Any] = {
    "audio_topic": "/audio", "format": "S16LE", "sample_rate_hz": 22050, "channels": 1,
    "clock": "receive", "stamp": "start", "audio_offset_s": 0.0, "duration_s": 63.9,
}


def test_reading_changes_are_phrased_for_people() -> None:
    a = Reading(**FIELDS)
    b = dataclasses.replace(a, format="F32LE", sample_rate_hz=44100, channels=2, clock="header",
                            stamp="end", duration_s=7.99, audio_offset_s=-0.09)
    assert a.changes_to(b) == [
        "format S16LE -> F32LE", "rate 22050 -> 44100 Hz", "channels 1 -> 2",
        "clock receive -> header", "stamp start -> end", "decoded duration 63.9 -> 7.99 s",
        "first sample at 0.000000 -> -0.090000 s"]
    assert a.changes_to(a) == []
    # Rounding to the microsecond of the file is no change.
    assert a.changes_to(dataclasses.replace(a, duration_s=63.9000004)) == []


def test_a_changed_noise_reference_is_named() -> None:
    a = Reading(**FIELDS, denoise="reference", noise_ref={"name": "hum.wav", "blake2b": "ab"})
    same_name = dataclasses.replace(a, noise_ref={"name": "hum.wav", "blake2b": "cd"})
    other = dataclasses.replace(a, noise_ref={"name": "robo.wav", "blake2b": "ab"})
    assert a.changes_to(same_name) == ["noise reference hum.wav -> hum.wav (its contents "
                                       "changed)"]
    assert a.changes_to(other) == ["noise reference hum.wav -> robo.wav"]


def test_times_are_kept_to_the_microsecond_and_round_trip() -> None:
    reading = Reading(**{**FIELDS, "audio_offset_s": -0.09000049, "duration_s": 7.9999996})
    assert (reading.audio_offset_s, reading.duration_s) == (-0.09, 8.0)
    assert Reading.from_dict(reading.to_dict()) == reading


@pytest.mark.parametrize(
    ("changes", "needle"),
    [
        ({"sample_rate_hz": 0}, "sample_rate_hz"),
        ({"channels": True}, "channels"),
        ({"audio_topic": ""}, "audio_topic"),
        ({"stamp": "middle"}, "stamp"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"duration_s": -1.0}, "duration_s"),
        ({"noise_ref": {"name": "x.wav"}}, "noise_ref"),
    ],
)
def test_an_invalid_reading_cannot_be_made(changes: dict[str, Any], needle: str) -> None:
    with pytest.raises(LabelFileError, match=needle):
        Reading(**{**FIELDS, **changes})


def test_from_dict_names_the_file_and_the_keys(tmp_path: Path) -> None:
    path = tmp_path / "bag.contact.json"
    with pytest.raises(LabelFileError, match="exactly the keys") as info:
        Reading.from_dict({**Reading(**FIELDS).to_dict(), "extra": 1}, path)
    assert info.value.path == path
    with pytest.raises(LabelFileError, match="sample_rate_hz") as info:
        Reading.from_dict({**Reading(**FIELDS).to_dict(), "sample_rate_hz": -5}, path)
    assert info.value.path == path


def test_the_recorder_is_recorded_and_a_schema_2_reading_loads_without_it() -> None:
    sounddevice = Reading(**FIELDS, recorder="sounddevice_ros")
    assert sounddevice.to_dict()["recorder"] == "sounddevice_ros"
    assert "from /audio (sounddevice_ros), receive clock (stamp start)" in sounddevice.describe()
    old = {k: v for k, v in sounddevice.to_dict().items() if k != "recorder"}
    loaded = Reading.from_dict(old)
    assert loaded.recorder == "unknown"
    # A reading that did not record its recorder is no change; another recorder is one.
    assert loaded.changes_to(sounddevice) == [] and sounddevice.changes_to(loaded) == []
    assert sounddevice.changes_to(dataclasses.replace(sounddevice, recorder="naoqi")) == [
        "recorder sounddevice_ros -> naoqi"]
    with pytest.raises(LabelFileError, match="recorder must be a non-empty string"):
        Reading(**FIELDS, recorder="")

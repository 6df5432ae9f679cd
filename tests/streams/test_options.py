"""Reading options are checked where they are made (the one validation idiom,
errors.check_parameters): each bad value named and quoted, before any bag is read."""

from __future__ import annotations

import dataclasses

import pytest

from contact_viewer.errors import ConfigError, ParameterError, check_parameters, one_of
from contact_viewer.streams.options import ReadOptions


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"audio_rate": 0}, "audio_rate=0 is out of range: must be an integer from 1000 to "
         "768000 (Hz, what a sound card records)"),
        ({"audio_rate": 3}, "audio_rate=3 is out of range: must be an integer from 1000 to "
         "768000 (Hz, what a sound card records)"),
        ({"audio_rate": 999}, "audio_rate=999 is out of range"),
        ({"audio_rate": 768001}, "audio_rate=768001 is out of range"),
        ({"force_reading": "yes"}, "force_reading='yes' is out of range: must be true or false"),
        ({"audio_rate": 22050.5}, "audio_rate=22050.5 is out of range"),
        ({"audio_rate": True}, "audio_rate=True is out of range"),
        ({"audio_channels": 0}, "audio_channels=0 is out of range: must be an integer >= 1"),
        ({"audio_format": "ALAW"}, "audio_format='ALAW' is out of range: must be one of 'S8'"),
        ({"clock": "gps"}, "clock='gps' is out of range: must be one of 'receive', 'header'"),
        ({"audio_stamp": "middle"},
         "audio_stamp='middle' is out of range: must be one of 'start', 'end'"),
    ],
)
def test_bad_option_is_refused_naming_the_value(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError) as err:
        ReadOptions(**changes)  # type: ignore[arg-type]
    assert message in err.value.message
    assert isinstance(err.value, ConfigError) and err.value.exit_code == 2
    # dataclasses.replace (how the command line lays its flags over the config) checks too.
    with pytest.raises(ParameterError, match=message.split(" is ")[0]):
        dataclasses.replace(ReadOptions(), **changes)  # type: ignore[arg-type]


def test_good_options_pass() -> None:
    options = ReadOptions(audio_rate=44100, audio_channels=2, audio_format="float32",
                          clock="header", audio_stamp="start")
    assert (options.audio_rate, options.audio_format, options.audio_stamp) == (
        44100, "float32", "start")
    assert ReadOptions().clock == "receive"
    # What a sound card records, both ends included; ``auto`` is a format.
    assert ReadOptions(audio_rate=1000).audio_rate == 1000
    assert ReadOptions(audio_rate=768000).audio_rate == 768000
    assert ReadOptions(audio_format=" Auto ").audio_format_name == "auto"
    assert ReadOptions(audio_format="float32").audio_format_name == "F32LE"
    assert ReadOptions().force_reading is False


def test_check_parameters_reports_the_first_failure_only() -> None:
    check_parameters([("a", 1, True, "anything")])
    with pytest.raises(ParameterError) as err:
        check_parameters([("a", 1, True, "x"), ("b", -2.5, False, ">= 0 s"),
                          ("c", "z", False, one_of(("p", "q")))])
    assert err.value.message == "b=-2.5 is out of range: must be >= 0 s"
    assert one_of(("p", "q")) == "one of 'p', 'q'"

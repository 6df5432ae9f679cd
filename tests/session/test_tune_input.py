"""``session.tune_input.finite_number``: the one reader of tune's numbers, a typed command's
words (``cli.tune_commands``) and the page's JSON fields (``annotate.controller``), each with
its message for what is no finite number."""

from __future__ import annotations

import pytest

from contact_viewer.errors import ConfigError, ParameterError
from contact_viewer.session.tune_input import finite_number


@pytest.mark.parametrize(("word", "value"), [("1.5", 1.5), ("-2", -2.0), ("1e-3", 0.001),
                                             (" 4 ", 4.0)])
def test_a_typed_number_is_read(word: str, value: float) -> None:
    assert finite_number(word) == value


@pytest.mark.parametrize(("word", "message"), [
    ("soon", "'soon' is not a number"),
    ("", "'' is not a number"),
    ("1,5", "'1,5' is not a number"),
    ("inf", "'inf' must be a finite number"),
    ("-Infinity", "'-Infinity' must be a finite number"),
    ("nan", "'nan' must be a finite number"),
])
def test_a_typed_word_that_is_no_finite_number_is_refused(word: str, message: str) -> None:
    with pytest.raises(ParameterError) as caught:
        finite_number(word)
    assert caught.value.message == message


@pytest.mark.parametrize("value", [3, 0, -0.25, 1e9])
def test_a_field_is_a_number(value: float) -> None:
    number = finite_number(value, "t")
    assert number == value and type(number) is float


@pytest.mark.parametrize("value", ["4.0", "soon", True, None, float("inf"), float("nan"), [1]])
def test_a_field_that_is_no_finite_number_is_refused(value: object) -> None:
    """JSON text is not read as a number (the page sends numbers); nor is ``true``."""
    with pytest.raises(ParameterError) as caught:
        finite_number(value, "t")
    assert caught.value.message == f"'t' must be a finite number, not {value!r}"


def test_the_error_raised_is_the_callers() -> None:
    with pytest.raises(ConfigError, match=r"^'value' must be a finite number, not 'x'$"):
        finite_number("x", "value", error=ConfigError)
    with pytest.raises(ConfigError, match=r"^'x' is not a number$"):
        finite_number("x", error=ConfigError)

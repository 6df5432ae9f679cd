"""One root error, one subclass per kind of failure.

Library code raises these with the offending file or value in the message; only the CLI
turns them into one-line messages and exit codes. Causes are kept (``raise ... from err``).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


class ContactViewerError(Exception):
    """Root of every error this package raises on purpose."""

    #: Exit status the CLI uses for this kind of failure.
    exit_code: int = 1

    def __init__(self, message: str, *, path: Path | str | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)


class BagError(ContactViewerError):
    """The bag cannot be used: missing, not a bag, empty, damaged, no messages."""

    exit_code = 2


class StreamError(ContactViewerError):
    """A stream in the bag cannot be decoded (unsupported audio coding, bad image encoding)."""

    exit_code = 2


class ConfigError(ContactViewerError):
    """A configuration file or option is invalid."""

    exit_code = 2


class ParameterError(ConfigError):
    """A parameter (a number, a choice) is outside its allowed values."""


class LabelFileError(ContactViewerError):
    """A label file is corrupt, from a newer schema, or belongs to another bag."""

    exit_code = 3


class ModelError(ContactViewerError):
    """A model directory is missing, incomplete or does not fit the data."""

    exit_code = 4


class OutputError(ContactViewerError):
    """An output file or folder cannot be written (permissions, a full disk, a missing drive)."""

    exit_code = 2


class ViewerError(ContactViewerError):
    """The Rerun viewer or sink could not be started."""

    exit_code = 5


def check_parameters(checks: Iterable[tuple[str, object, bool, str]]) -> None:
    """The one way inputs are checked at entry: raise ParameterError for the first ``(name,
    value, ok, allowed)`` whose ``ok`` is false, as ``name=value is out of range: must be
    allowed`` with the value quoted (``repr``), e.g. ``alpha_offset=2.0 is out of range: must be
    in [0, 1]``. Callers that know where the value came from (a config file's section, a
    command-line flag) re-raise it with that context.
    """
    for name, value, ok, allowed in checks:
        if not ok:
            raise ParameterError(f"{name}={value!r} is out of range: must be {allowed}")


def one_of(choices: Iterable[object]) -> str:
    """``one of 'a', 'b', 'c'``: the ``allowed`` text of a choice for :func:`check_parameters`."""
    return "one of " + ", ".join(repr(c) for c in choices)

"""``commands.failure``: the one-line message of a bug on one bag names where it was raised."""

from __future__ import annotations

import inspect
from pathlib import Path

from contact_viewer.commands.failure import internal_error_message


def _resize_while_exported() -> None:
    buffer = bytearray(b"abcd")
    view = memoryview(buffer)
    buffer += b"e"  # BufferError: the bag's flake in a Dask worker was one of these
    view.release()


def test_an_internal_error_names_its_file_and_line() -> None:
    try:
        _resize_while_exported()
    except BufferError as err:
        message = internal_error_message(Path("/data/probe_twig1.bag"), err)
    line = inspect.getsource(_resize_while_exported).splitlines().index(
        '    buffer += b"e"  # BufferError: the bag\'s flake in a Dask worker was one of these')
    first = inspect.getsourcelines(_resize_while_exported)[1]
    assert message == ("/data/probe_twig1.bag: internal error: BufferError: Existing exports "
                       "of data: object cannot be re-sized "
                       f"(at test_failure.py:{first + line})")

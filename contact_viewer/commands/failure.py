"""The failure of one bag: a command given several bags works on each; one that fails is a
:class:`Failure` (its message and exit status), reported and returned beside the results of
the others."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from contact_viewer.errors import ContactViewerError


@dataclass(frozen=True)
class Failure:
    """A bag (or a named path) a command could not work on; the others still ran.

    Attributes:
        path: what failed.
        message: the one-line reason (it names the file).
        exit_code: the exit status of its error (``ContactViewerError.exit_code``).
    """

    path: Path
    message: str
    exit_code: int

    @classmethod
    def of(cls, path: Path, err: ContactViewerError) -> Failure:
        """The failure of ``path`` with ``err`` (the path is put in front when the error
        does not name a file)."""
        return cls(Path(path), str(err) if err.path is not None else f"{path}: {err}",
                   err.exit_code)


def internal_error_message(path: Path, err: BaseException) -> str:
    """The one-line message of an unexpected error (a bug) on ``path``, with where it was
    raised (the innermost frame's file and line), so a rare one is found from its line."""
    import traceback

    frames = traceback.extract_tb(err.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{path}: internal error: {type(err).__name__}: {err}{where}"


def worst_status(failures: Iterable[Failure]) -> int:
    """The highest exit status among ``failures`` (0 when there is none)."""
    return max((f.exit_code for f in failures), default=0)

"""What the commands share: the failure of one bag, and finding the bags named.

A command given several bags works on each; one that fails is a :class:`Failure` (its
message and exit status), reported and returned beside the results of the others.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from contact_viewer.errors import ContactViewerError

if TYPE_CHECKING:
    from contact_viewer.commands.progress import Progress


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


def worst_status(failures: Iterable[Failure]) -> int:
    """The highest exit status among ``failures`` (0 when there is none)."""
    return max((f.exit_code for f in failures), default=0)


def discover(paths: Sequence[Path], progress: Progress | None = None
             ) -> tuple[list[Path], list[Failure]]:
    """The bags named and those found in the folders named (``bag.discover.find_bags``),
    and a failure per path that is no bag and holds none (reported to ``progress``)."""
    from contact_viewer.bag.discover import find_bags

    bags, problems = find_bags([Path(p) for p in paths])
    failures = []
    for problem in problems:
        failure = Failure(Path(problem.path) if problem.path is not None else Path(),
                          str(problem), problem.exit_code)
        failures.append(failure)
        if progress is not None:
            progress.error(failure.message)
    return bags, failures


def named_one_bag(paths: Sequence[Path], bags: Sequence[Path]) -> bool:
    """Whether one bag was named (not found in a folder): commands then print one object
    rather than a list."""
    from contact_viewer.bag.discover import is_ros2_folder

    return len(paths) == 1 and len(bags) == 1 and (
        not Path(paths[0]).is_dir() or is_ros2_folder(Path(paths[0])))

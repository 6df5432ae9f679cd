"""What the commands share: finding the bags named (each path that is no bag becomes a
:class:`~contact_viewer.commands.failure.Failure`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from contact_viewer.commands.failure import Failure
from contact_viewer.commands.progress import Progress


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

"""What the commands share: finding the bags named (each path that is no bag becomes a
:class:`~contact_viewer.commands.failure.Failure`); telling what opening a tune session
noticed (``tune`` and ``annotate``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from contact_viewer.commands.failure import Failure
from contact_viewer.commands.progress import Progress

if TYPE_CHECKING:
    from contact_viewer.viewer.tune import LiveTune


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


def report_opening(live: LiveTune, explicit: Mapping[str, float], progress: Progress
                   ) -> dict[str, float]:
    """Tell ``progress`` what opening the tune session ``live`` noticed (the reading's, the
    analysis' and the label file's warnings; the audio's reading, e.g. ``audio: F32LE 44100
    Hz 2 ch from /audio (sounddevice_ros), receive clock (stamp end), ...``; its notes);
    return the parameters of ``explicit`` (given on the command line) that differ from the
    session's, for one undoable change."""
    for warning in live.session.warnings:
        progress.warn(warning)
    if live.session.reading is not None:
        progress.note(f"audio: {live.session.reading.describe()}")
    for note in live.notes:
        progress.note(note)
    params = live.session.params
    return {k: v for k, v in explicit.items() if getattr(params, k) != v}

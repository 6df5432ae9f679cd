"""``info``: what is in each bag: topics, types, counts, rates, roles, the decoded audio."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from contact_viewer.commands.common import discover, named_one_bag
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.errors import ContactViewerError
from contact_viewer.streams.options import ReadOptions


@dataclass(frozen=True)
class InfoSettings:
    """How ``info`` reads the bags.

    Attributes:
        read: topics, fallback audio format, clock, stamp convention.
        label: the class shown for every bag; None = from each bag's file name.
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    label: str | None = None


@dataclass
class InfoResult:
    """What ``info`` found.

    Attributes:
        summaries: one ``streams.summary.bag_summary`` dict per bag read, in order.
        failures: the bags (and folders holding none) that could not be read.
        single: one bag was named: it is shown as one object, not a list.
    """

    summaries: list[dict[str, Any]] = field(default_factory=list)
    failures: list[Failure] = field(default_factory=list)
    single: bool = False

    @property
    def exit_status(self) -> int:
        return worst_status(self.failures)


def bag_info(bags: Sequence[Path], settings: InfoSettings | None = None,
             progress: Progress | None = None) -> InfoResult:
    """Read each bag (folders: every bag in them) and summarise it.

    A bag that cannot be read is reported to ``progress`` and listed in ``failures``;
    the others are still read.
    """
    from contact_viewer.segments.classes import class_from_filename
    from contact_viewer.streams.read import read_bag
    from contact_viewer.streams.summary import bag_summary

    settings = settings or InfoSettings()
    progress = progress or Progress()
    found, failures = discover(bags, progress)
    result = InfoResult(failures=failures, single=named_one_bag(bags, found))
    for bag in found:
        try:
            data = read_bag(bag, settings.read, keep_audio=False)  # counted, not kept
        except ContactViewerError as err:
            result.failures.append(progress.fail(bag, err))
            continue
        result.summaries.append(bag_summary(data, settings.label or class_from_filename(bag)))
    return result

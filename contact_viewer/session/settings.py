"""Typed settings of one bag session: how it is read, analysed and where its labels live.

A command builds one :class:`SessionSettings` per bag (the noise reference can depend on the
bag's embodiment) and hands it to ``BagSession.open``; nothing below the command line reads
``argparse``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal

from contact_viewer.errors import ConfigError
from contact_viewer.session.analysis import AnalysisSettings, ForceSettings
from contact_viewer.streams.options import ReadOptions

#: What a session does with the bag's label file:
#:
#: ``use``
#:     its intervals are the bag's (checked against this reading, ``check_labels``); a
#:     corrupt, foreign or newer file is an error (LabelFileError) raised before the bag is
#:     read (``segment``, ``dataset``, ``train``, ``evaluate``).
#: ``fallback``
#:     the same, except that a file that cannot be used becomes one warning and the
#:     automatic intervals are used; the file is left as it is (``view``).
#: ``ignore``
#:     label files are not looked at: the automatic segmentation is the truth.
LabelPolicy = Literal["use", "fallback", "ignore"]

#: The policies, in the order documented above.
LABEL_POLICIES: Final[tuple[LabelPolicy, ...]] = ("use", "fallback", "ignore")


@dataclass(frozen=True)
class SessionSettings:
    """Everything a :class:`~contact_viewer.session.bag_session.BagSession` needs besides
    the bag.

    Attributes:
        read: topics, fallback audio format, clock, stamp convention.
        analysis: segmentation parameters, class, noise reference and denoise mode.
        labels_dir: folder of label files; None = beside the bag (or the default labels
            folder when that is read-only), see ``label_file.find_label_file``.
        label_policy: see :data:`LabelPolicy`.
        force: how force contact is found and compared with the audio intervals.
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    labels_dir: Path | None = None
    label_policy: LabelPolicy = "use"
    force: ForceSettings = field(default_factory=ForceSettings)

    def __post_init__(self) -> None:
        if self.label_policy not in LABEL_POLICIES:
            raise ConfigError(f"label policy {self.label_policy!r} is unknown; known: "
                              f"{', '.join(LABEL_POLICIES)}")

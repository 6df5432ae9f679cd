"""Settings shared by the commands: how their bags are read, analysed and labelled.

A command works on many bags; one bag's :class:`~contact_viewer.session.settings.
SessionSettings` can depend on the bag (its noise reference is its embodiment's).
:class:`BagSettings` holds what the command was given and :meth:`BagSettings.session_for`
resolves it for one bag. ``BagSettings.from_config`` starts from a TOML config file
(``contact_viewer.config``); the command line puts its options on top.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

from contact_viewer.errors import ConfigError
from contact_viewer.fsio import check_writable
from contact_viewer.segments.params import SegmentationParams, preset
from contact_viewer.signals.denoise import DenoiseMode
from contact_viewer.streams.options import ReadOptions

if TYPE_CHECKING:
    from contact_viewer.config import AppConfig
    from contact_viewer.session.analysis import AnalysisSettings
    from contact_viewer.session.settings import LabelPolicy, SessionSettings


def _frozen(mapping: Mapping[str, Path]) -> Mapping[str, Path]:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class AnalysisChoice:
    """How every bag of a command is segmented and denoised.

    Attributes:
        params: segmentation parameters.
        preset: the name recorded with them (``paper``, ``tree_classifier``, or
            ``NAME+custom`` when parameters were changed from the preset).
        label: the class of every bag; None = from each bag's file name.
        denoise: ``reference``, ``adaptive`` or ``off``; None = ``reference`` for a bag
            that has a noise reference, else ``off``.
        noise_ref: the noise reference WAV of every bag (``--noise-ref``), or None.
        noise_refs: noise reference WAV per embodiment (``probe``, ``robot``: the config
            file's ``[denoise]``), used when ``noise_ref`` is None.
    """

    params: SegmentationParams = field(default_factory=SegmentationParams)
    preset: str = "paper"
    label: str | None = None
    denoise: DenoiseMode | None = None
    noise_ref: Path | None = None
    noise_refs: Mapping[str, Path] = field(default_factory=lambda: _frozen({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_refs", _frozen(self.noise_refs))

    @classmethod
    def from_config(cls, config: AppConfig, *, preset_name: str | None = None,
                    changes: Mapping[str, float] | None = None, label: str | None = None,
                    denoise: DenoiseMode | None = None, no_denoise: bool = False,
                    noise_ref: Path | None = None) -> AnalysisChoice:
        """The config file's choice with these on top.

        Args:
            config: the loaded config file (or ``AppConfig()``).
            preset_name: a preset replacing the config's parameters.
            changes: parameters changed one by one (``{"alpha_offset": 0.2}``); the preset
                is then recorded as ``NAME+custom``.
            label: every bag's class.
            denoise: the denoise mode (overrides the config's ``[denoise] mode``).
            no_denoise: ``off``, whatever the config says.
            noise_ref: every bag's noise reference.

        Raises:
            ConfigError: ``no_denoise`` with another ``denoise`` mode.
            ParameterError: a changed parameter is out of range.
        """
        name = preset_name or config.preset
        params = preset(preset_name) if preset_name else config.params
        if changes:
            params = params.replace(**dict(changes))
        mode = denoise or config.denoise_mode
        if no_denoise:
            if denoise not in (None, "off"):
                raise ConfigError(f"--no-denoise contradicts --denoise {denoise}")
            mode = "off"
        return cls(params=params, preset=f"{name}+custom" if changes else name, label=label,
                   denoise=mode, noise_ref=noise_ref, noise_refs=config.noise_refs)

    def for_bag(self, bag: Path) -> AnalysisSettings:
        """The analysis settings of ``bag``: its embodiment's noise reference, unless one
        reference is given for every bag.

        Raises:
            ConfigError: mode ``reference`` and no reference for this bag's embodiment.
        """
        from contact_viewer.session.analysis import AnalysisSettings, embodiment_from_filename

        noise = None
        if self.denoise != "off":
            embodiment = embodiment_from_filename(bag)
            noise = self.noise_ref or self.noise_refs.get(embodiment)
            if self.denoise == "reference" and noise is None:
                raise ConfigError(f"--denoise reference: no noise reference for this "
                                  f"{embodiment} bag: pass --noise-ref WAV or set "
                                  f"{embodiment} = \"WAV\" under [denoise] in the --config "
                                  "file", path=bag)
        return AnalysisSettings(params=self.params, preset=self.preset, label=self.label,
                                noise_ref=noise, denoise=self.denoise)


@dataclass(frozen=True)
class BagSettings:
    """How a command reads its bags, analyses them and finds their label files.

    Attributes:
        read: topics, fallback audio format (rate in Hz, channels, coding), clock, stamp.
        analysis: segmentation and denoising (resolved per bag by :meth:`analysis_for`).
        labels_dir: folder of label files; None = beside each bag (or the default labels
            folder when the bag's folder is read-only).
    """

    read: ReadOptions = field(default_factory=ReadOptions)
    analysis: AnalysisChoice = field(default_factory=AnalysisChoice)
    labels_dir: Path | None = None

    @classmethod
    def from_config(cls, config: AppConfig, *, labels_dir: Path | None = None) -> BagSettings:
        """A config file's reading options, parameters and noise references, as they are."""
        return cls(read=config.read, analysis=AnalysisChoice.from_config(config),
                   labels_dir=labels_dir)

    def check_labels_dir(self) -> None:
        """For a command that writes label files, before its work: OutputError naming
        ``labels_dir`` when it is given and cannot be written (created if missing)."""
        if self.labels_dir is not None:
            check_writable(self.labels_dir, folder=True)

    def analysis_for(self, bag: Path) -> AnalysisSettings:
        """``bag``'s analysis settings (see :meth:`AnalysisChoice.for_bag`)."""
        return self.analysis.for_bag(bag)

    def session_for(self, bag: Path, *, label_policy: LabelPolicy = "use") -> SessionSettings:
        """``bag``'s session settings, its label file used under ``label_policy`` (``view``
        falls back to the automatic intervals: ``fallback``).

        Raises:
            ConfigError: no noise reference for a ``reference`` mode.
        """
        from contact_viewer.session.settings import SessionSettings

        return SessionSettings(read=self.read, analysis=self.analysis_for(bag),
                               labels_dir=self.labels_dir, label_policy=label_policy)

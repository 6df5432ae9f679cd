"""Segmentation parameters, their allowed ranges, and the two presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from contact_viewer.errors import ParameterError, check_parameters

#: Bumped whenever a change to the algorithm can move an interval; stored in label files.
ALGORITHM_VERSION = 2


@dataclass(frozen=True)
class SegmentationParams:
    """Parameters of the paper's segmentation (Data Annotation section).

    Attributes:
        frame_length: RMS frame, samples.
        hop_length: RMS hop, samples; the envelope E(t) is evaluated once a hop.
        smoothing_s: moving-average window applied to the RMS envelope, seconds.
        noise_percentile: percentile of E giving F_noise (paper: 10).
        signal_percentile: percentile of E giving F_signal (paper: 90).
        alpha_offset: T_contact = F_noise + (F_signal - F_noise) * alpha_offset, in [0, 1].
        beta_factor: T_non-contact = beta_factor * T_contact, in (0, 1].
        delta_min_s: minimum duration of any interval, seconds.
        gamma_squeeze_s: contact runs separated by at most this gap are merged, seconds.
        min_contrast: an optional fixed guard: if F_signal < min_contrast * F_noise no
            contact interval is reported (>= 1; 1 turns it off, the default: the noise guard
            decides).
        noise_k: the noise guard: E counts as contact only above the noise floor's median
            plus ``noise_k`` robust standard deviations, and a contact interval must be
            above that for ``delta_min_s`` in total (>= 0; see
            :func:`contact_viewer.segments.segment.noise_floor`).
    """

    frame_length: int = 512
    hop_length: int = 128
    smoothing_s: float = 0.02
    noise_percentile: float = 10.0
    signal_percentile: float = 90.0
    alpha_offset: float = 0.15
    beta_factor: float = 0.5
    delta_min_s: float = 1.0
    gamma_squeeze_s: float = 0.3
    min_contrast: float = 1.0
    noise_k: float = 5.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ParameterError naming the first parameter outside its allowed range."""
        checks: list[tuple[str, bool, str]] = [
            ("frame_length", self.frame_length >= 2, "an integer >= 2 (samples)"),
            ("hop_length", 1 <= self.hop_length <= self.frame_length,
             "an integer in [1, frame_length] (samples)"),
            ("smoothing_s", self.smoothing_s >= 0, ">= 0 seconds"),
            ("noise_percentile", 0 <= self.noise_percentile < self.signal_percentile,
             "in [0, signal_percentile)"),
            ("signal_percentile", self.signal_percentile <= 100, "in (noise_percentile, 100]"),
            ("alpha_offset", 0 <= self.alpha_offset <= 1, "in [0, 1]"),
            ("beta_factor", 0 < self.beta_factor <= 1, "in (0, 1]"),
            ("delta_min_s", self.delta_min_s >= 0, ">= 0 seconds"),
            ("gamma_squeeze_s", self.gamma_squeeze_s >= 0, ">= 0 seconds"),
            ("min_contrast", self.min_contrast >= 1, ">= 1"),
            ("noise_k", self.noise_k >= 0, ">= 0 (robust standard deviations)"),
        ]
        check_parameters((name, getattr(self, name), ok, allowed) for name, ok, allowed in checks)

    def replace(self, **changes: Any) -> SegmentationParams:
        """Return a copy with some fields changed (validated; unknown names refused)."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ParameterError(
                f"unknown segmentation parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}"
            )
        coerced = {k: _coerce(k, v, type(getattr(self, k))) for k, v in changes.items()}
        return dataclasses.replace(self, **coerced)

    def to_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)


def _coerce(name: str, value: Any, kind: type) -> Any:
    try:
        if kind is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(value)
        return float(value)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"{name}={value!r} is not a valid {kind.__name__}") from err


#: The paper's text (0.15, 0.5, 0.3 s, 1 s) and the authors' committed config
#: (iamlab-cmu/tree_classifier: 0.15, 0.1, 0.5 s, 0.05 s).
PRESETS: dict[str, SegmentationParams] = {
    "paper": SegmentationParams(),
    "tree_classifier": SegmentationParams(beta_factor=0.1, gamma_squeeze_s=0.5, delta_min_s=0.05),
}


def preset(name: str) -> SegmentationParams:
    """Return a preset by name, or raise ParameterError listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError as err:
        raise ParameterError(f"unknown preset {name!r}; known: {', '.join(PRESETS)}") from err

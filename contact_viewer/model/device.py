"""Where and how the frozen encoders run: device, batch size, precision, CPU threads.

These are run-time choices, not part of a model (a model trained on a GPU predicts the same
on a CPU), so they live here and not in ``config.json``. ``auto`` takes a GPU when torch sees
one, else the CPU. Nothing heavy is imported until :func:`resolve_device` runs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

from contact_viewer.errors import ParameterError

DeviceName = Literal["auto", "cpu", "cuda"]
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")

#: Windows per encoder forward pass (the 15 s benchmark bag's run with base-size encoders
#: peaked at 2.7 GB of memory in all, ``benchmarks/bench_model.py``).
DEFAULT_BATCH = 8


@dataclass(frozen=True)
class EncoderRuntime:
    """How the encoders run.

    Attributes:
        device: ``auto`` (a GPU when torch sees one, else the CPU), ``cpu`` or ``cuda``.
        batch_size: windows per encoder forward pass, >= 1.
        half: float16 encoders on a GPU (refused on a CPU). Embeddings come back float32.
        threads: torch CPU threads, or None for every core this process may use.
    """

    device: DeviceName = "auto"
    batch_size: int = DEFAULT_BATCH
    half: bool = False
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.device not in DEVICES:
            raise ParameterError(f"device {self.device!r} is not one of {', '.join(DEVICES)}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) \
                or self.batch_size < 1:
            raise ParameterError(f"batch size {self.batch_size!r} must be a whole number >= 1")
        if self.threads is not None and self.threads < 1:
            raise ParameterError(f"threads {self.threads!r} must be >= 1")


def unused_runtime(kind: str, runtime: EncoderRuntime) -> str | None:
    """The warning when ``runtime`` asks a model of ``kind`` for what it has no use for.

    A ``features`` model has no encoders: its features and its small MLP run on the CPU (in
    numpy, milliseconds a bag) whatever the device options say, so ``--device cuda``,
    ``--half`` and ``--batch-size`` (or the config's ``[model]``) change nothing; the output is
    the same. A warning, not an error: a config's ``[model] device = "cuda"`` meant for fusion
    runs must not stop a features run. None for a fusion model, or when nothing was asked
    that differs from what happens anyway (``auto`` or ``cpu``, full precision, the default
    batch size).
    """
    if kind != "features":
        return None
    asked = [what for what, on in (("device cuda", runtime.device == "cuda"),
                                   ("half precision", runtime.half),
                                   (f"batch size {runtime.batch_size}",
                                    runtime.batch_size != DEFAULT_BATCH)) if on]
    if not asked:
        return None
    named = asked[0] if len(asked) == 1 else f"{', '.join(asked[:-1])} and {asked[-1]}"
    return (f"{named} {'has' if len(asked) == 1 else 'have'} no effect: a features "
            "model has no encoders and runs on the CPU (--device, --half, --batch-size and "
            "[model] in the config are for fusion models)")


def available_cpus() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def resolve_device(runtime: EncoderRuntime) -> str:
    """The torch device name (``cpu`` or ``cuda``) ``runtime`` asks for.

    Also sets torch's CPU threads (``runtime.threads`` or :func:`available_cpus`).

    Raises:
        ParameterError: ``cuda`` asked for and torch sees no GPU; ``half`` on a CPU.
    """
    import torch

    torch.set_num_threads(runtime.threads or available_cpus())
    has_gpu = bool(torch.cuda.is_available())
    if runtime.device == "cuda" and not has_gpu:
        raise ParameterError("--device cuda: torch sees no GPU here (torch.cuda.is_available() "
                             "is False: no NVIDIA driver, or a CPU-only torch build); use "
                             "--device cpu or auto")
    device = "cuda" if runtime.device == "cuda" or (runtime.device == "auto" and has_gpu) \
        else "cpu"
    if runtime.half and device == "cpu":
        raise ParameterError("half precision runs on a GPU only (float16 on this CPU is "
                             "slower and less exact); leave it off with --device cpu")
    return device

"""Loading a model directory (``config.json`` + ``model.safetensors``), checks first."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.fsio import file_digest
from contact_viewer.model.base import Model, digest, require_model_extra
from contact_viewer.model.config import CONFIG_FILE, ENCODER_NAMES, WEIGHTS_FILE, ModelConfig
from contact_viewer.model.device import EncoderRuntime

#: Two window lengths closer than this are the same (float noise in JSON), seconds.
WINDOW_TOLERANCE_S = 1e-6


def load_model(
    directory: Path | str,
    *,
    classes: Sequence[str] | None = None,
    window_s: float | None = None,
    encoders: Mapping[str, Path | str] | None = None,
    runtime: EncoderRuntime | None = None,
) -> Model:
    """Load a features or fusion model from its directory.

    Every cheap check runs before any weights are read: the directory and both files exist,
    the config is valid, the model predicts ``classes`` (same names, same order) and was
    trained on ``window_s``-second windows, and (fusion) every encoder path exists. Fusion
    encoders themselves load on first use.

    Args:
        directory: the model directory.
        classes: the class order the caller needs, or None to accept the model's.
        window_s: the window length the caller will use, seconds, or None to accept any.
        encoders: encoder name (``ast``, ``clap``, ``vit``) -> local path, overriding the
            paths in the config (e.g. when the encoders moved).
        runtime: where and how fusion encoders run (device, batch size, half precision);
            default ``auto``. Unused by a features model.

    Raises:
        ModelError: naming the directory or file and the problem.
    """
    d = Path(directory).expanduser()
    if not d.exists():
        raise ModelError("model directory not found", path=d)
    if not d.is_dir():
        raise ModelError(f"not a model directory (expected a folder holding {CONFIG_FILE} and "
                         f"{WEIGHTS_FILE})", path=d)
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        if not (d / name).is_file():
            raise ModelError(f"model directory is incomplete: {name} is missing", path=d)
    config = ModelConfig.load(d / CONFIG_FILE)
    if classes is not None and tuple(classes) != tuple(config.classes):
        raise ModelError(f"model predicts classes {list(config.classes)}, but "
                         f"{list(classes)} are needed", path=d)
    if window_s is not None and abs(window_s - config.window_s) > WINDOW_TOLERANCE_S:
        raise ModelError(f"model was trained on {config.window_s:g} s windows, not the "
                         f"{window_s:g} s asked for", path=d)
    unknown = sorted(set(encoders or {}) - set(ENCODER_NAMES))
    if unknown:
        raise ModelError(f"unknown encoder name(s) {unknown}; known: {', '.join(ENCODER_NAMES)}")

    weights_digest = file_digest(d / WEIGHTS_FILE, what="weights file", error=ModelError)
    model_id = digest(config.kind, (d / CONFIG_FILE).read_bytes(), weights_digest)
    weights = _read_weights(d / WEIGHTS_FILE)

    if config.kind == "features":
        from contact_viewer.model.features_model import FeaturesModel

        return FeaturesModel(config, weights, directory=d, model_id=model_id)

    require_model_extra("the fusion model")
    from contact_viewer.model.encoders import FusionEncoders
    from contact_viewer.model.fusion import FusionModel

    paths: dict[str, Path] = {}
    for name in ENCODER_NAMES:
        override = (encoders or {}).get(name)
        resolved = Path(override).expanduser() if override is not None else \
            config.resolve_encoder(name, d)
        if resolved is not None:
            paths[name] = resolved
    if not config.fusion.input_dims:
        raise ModelError("fusion config lacks fusion.input_dims (was it trained?)", path=d)
    return FusionModel(config, FusionEncoders(config, paths, runtime), weights, directory=d,
                       model_id=model_id)


def _read_weights(path: Path) -> dict[str, npt.NDArray[Any]]:
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ModelError(f"weights file cannot be read: {err}", path=path) from err

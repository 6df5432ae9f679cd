"""The model pass from a bag path in one call, for tests: open the bag in a session and
prepare or predict it (the commands open their sessions themselves and call
``model.bagpass.prepare_session`` / ``predict_session``)."""

from __future__ import annotations

from pathlib import Path

from contact_viewer.model.bagpass import BagInput, BagPredictions, predict_session, prepare_session
from contact_viewer.model.base import Model
from contact_viewer.model.cache import ModelCache
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WindowRule
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings


def prepare_bag(bag: Path, *, window_s: float, stride_s: float, labels_dir: Path | None = None,
                window_rule: WindowRule = DEFAULT_WINDOW_RULE, needs_images: bool = False
                ) -> BagInput:
    """``bag`` (default reading and analysis, label files from ``labels_dir``) prepared on
    the window grid ``window_s`` / ``stride_s`` seconds."""
    session = BagSession.open(Path(bag), SessionSettings(labels_dir=labels_dir))
    return prepare_session(session, window_s=window_s, stride_s=stride_s,
                           window_rule=window_rule, needs_images=needs_images)


def predict_bag(bag: Path, model: Model, *, cache: ModelCache | None = None) -> BagPredictions:
    """``model``'s predictions over ``bag`` (default reading and analysis, the model's stride)."""
    return predict_session(BagSession.open(Path(bag), SessionSettings()), model, cache=cache)

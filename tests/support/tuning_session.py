"""A tune session from a bag path in one call, for tests (``contact-viewer tune`` and
``annotate`` read the label file, open the bag session and start tuning themselves)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from contact_viewer.labels.values import utc_now
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.tuning import TuningSession, prepare_tuning


def open_tuning(bag: Path, settings: SessionSettings | None = None, *,
                user: str | None = None, clock: Callable[[], str] = utc_now) -> TuningSession:
    """Read ``bag`` (no viewer) and start tuning it, as ``tune`` does; see ``TuningSession``."""
    opening = prepare_tuning(bag, settings)
    session = BagSession.open(opening.bag, opening.settings, labels=opening.stored_labels,
                               saves_labels=True)
    return TuningSession(session, opening, user=user, clock=clock)

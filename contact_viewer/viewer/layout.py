"""The layout a recording is shown with: a named blueprint (``blueprints/``) or a .rbl file;
for ``tune`` and ``annotate``, the layout of the generations shown (:class:`TuneLayout`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import rerun as rr

from blueprints import paths
from contact_viewer.bag.roles import StreamRoles
from contact_viewer.errors import ConfigError
from contact_viewer.units import NS_PER_S

if TYPE_CHECKING:
    import rerun.blueprint as rrb


def check_blueprint(name: str) -> None:
    """Refuse what :func:`resolve_blueprint` would refuse (ConfigError: an unknown name, a .rbl
    file that does not exist) without building the layout."""
    import blueprints

    if name.endswith(".rbl"):
        if not Path(name).is_file():
            raise ConfigError("blueprint file not found", path=name)
    elif name not in blueprints.LAYOUTS:
        raise ConfigError(f"unknown blueprint {name!r}; known: "
                          f"{', '.join(blueprints.LAYOUTS)} or a .rbl file")


def resolve_blueprint(name: str, cameras: list[str], *, model: bool = False) -> Any:
    """The layout ``name`` for these camera entities, or None for a .rbl file (sent as a
    file, see :func:`layout_sender`).

    Raises:
        ConfigError: an unknown name, or a .rbl file that does not exist.
    """
    import blueprints

    check_blueprint(name)
    if name.endswith(".rbl"):
        return None
    return blueprints.build(name, cameras, model=model)


def opening_at(layout: rrb.Blueprint, at_s: float) -> rrb.Blueprint:
    """``layout`` (an ``rrb.Blueprint``) opening with the time cursor at ``at_s`` seconds on
    the ``bag_seconds`` timeline.

    Rerun 0.41's blueprint has no field for the cursor itself (``TimePanel`` takes a timeline,
    a play state, a loop mode and a time selection, no time), and a paused recording opens at
    its first time. A 1 ns time selection at ``at_s``, looped and playing, holds the cursor
    there when the recording opens (a .rrd file or a web viewer, nothing connected to it);
    pausing (space) then leaves it there and scrubbing works as usual. Where a viewer can be
    reached the command also pauses it at ``at_s`` (``viewer.cursor.ViewerCursor.seek``).
    """
    import rerun.blueprint as rrb
    import rerun.blueprint.components as rrbc

    t_ns = round(at_s * NS_PER_S)
    layout.time_panel = rrb.TimePanel(
        state="collapsed", timeline=paths.SECONDS_TIMELINE, play_state="playing",
        loop_mode="selection", time_selection=rrbc.AbsoluteTimeRange(t_ns, t_ns + 1))
    return layout


class LayoutSender:
    """A ``roles_sink`` that sends the layout ``blueprint`` (a name or a .rbl file) for the
    bag's cameras, once the reader knows them; ``model`` adds the prediction views.

    :meth:`send_at` sends it again opening at a time (:func:`opening_at`), once the bag is
    logged: the viewer clamps a time selection to the times it has when the blueprint
    arrives, so one sent before the data would land at the bag's first times.
    """

    def __init__(self, rec: rr.RecordingStream, blueprint: str, *, model: bool = False
                 ) -> None:
        self.rec = rec
        self.blueprint = blueprint
        self.model = model
        self.cameras: list[str] | None = None

    def __call__(self, roles: StreamRoles) -> None:
        self.cameras = [paths.camera(t) for t in roles.cameras]
        self._send(None)

    def send_at(self, at_s: float) -> bool:
        """Send the layout again, opening at ``at_s`` seconds (``bag_seconds``); False for a
        .rbl file (sent as it is) or before the cameras are known."""
        if self.cameras is None or self.blueprint.endswith(".rbl"):
            return False
        self._send(at_s)
        return True

    def _send(self, at_s: float | None) -> None:
        layout = resolve_blueprint(self.blueprint, self.cameras or [], model=self.model)
        if layout is None:
            self.rec.log_file_from_path(Path(self.blueprint))
            return
        if at_s is not None:
            layout = opening_at(layout, at_s)
        self.rec.send_blueprint(layout, make_active=True, make_default=True)


def layout_sender(rec: rr.RecordingStream, blueprint: str, *, model: bool = False
                  ) -> LayoutSender:
    """A :class:`LayoutSender` of ``blueprint`` into ``rec``."""
    return LayoutSender(rec, blueprint, model=model)


class TuneLayout:
    """The layout ``name`` for ``tune`` and ``annotate``, made for the generations shown
    (``blueprints.build(..., tune=...)``); a ``viewer.generations.LayoutMaker``.

    Raises:
        ConfigError: ``name`` is not a layout name (a ``.rbl`` file cannot show the current
            generation: tune sends its layout again after every change).
    """

    def __init__(self, name: str, *, model: bool = False) -> None:
        import blueprints

        if name not in blueprints.LAYOUTS:
            why = (" (tune sends its layout again after every change, to show the current "
                   "generation of thresholds and intervals; a .rbl file cannot do that)"
                   if name.endswith(".rbl") else "")
            raise ConfigError(f"unknown blueprint {name!r} for tune; known: "
                              f"{', '.join(blueprints.LAYOUTS)}{why}")
        self.name = name
        self.model = model  # the model's prediction and error lanes too
        self.cameras: list[str] = []

    def unshown(self) -> frozenset[str]:
        """Of what the session's logging may leave out (``viewer.bag_view.OMITTABLE``),
        what this layout shows in no view: a live viewer showing only it is not sent them
        (``tune``'s ``audio`` layout: the mel at the cursor and the force panels)."""
        import blueprints
        from contact_viewer.viewer.bag_view import OMITTABLE

        layout = self(0, 0)
        return frozenset(e for e in OMITTABLE if not blueprints.shows(layout, e))

    def send_first(self, rec: rr.RecordingStream, roles: StreamRoles) -> None:
        """A roles sink: the layout for the bag's cameras, sent before the bag is read."""
        self.cameras = [paths.camera(t) for t in roles.cameras]
        # (generation 0 in the previous view too: see ``viewer.generations``)
        rec.send_blueprint(self(0, 0, ()), make_active=True, make_default=True)

    def __call__(self, current: int, previous: int | None,
                 moved: tuple[str, ...] | None = None) -> Any:
        """The layout showing generation ``current``, ``previous`` beside it and, of the
        previous generation's thresholds, those in ``moved`` (None: both)."""
        import blueprints

        shown = paths.THRESHOLD_NAMES if moved is None else moved
        generations = blueprints.TuneGenerations(current, previous,
                                                 previous_thresholds=tuple(shown))
        return blueprints.build(self.name, self.cameras, model=self.model, tune=generations)

"""Everything that logs into Rerun and routes a recording: logging, layouts, sinks, the viewer.

``bag_view`` logs one bag session into a recording while the bag is read (``log``: its
streams and analysis; ``frames``: the camera frames, in column batches; ``waveform``: per
millisecond the lowest and highest sample; ``strip``: the aligned strip; ``timelines``: the
two timelines; ``info``: the info panel; ``predictions``: a model's lanes and the evaluation
summary); ``tune`` and ``generations`` show a tune session live (``LiveTune``); ``layout``
sends the layouts of ``blueprints``; ``sinks`` is where a recording goes (a native viewer, an
.rrd file, a local server, a remote viewer; ports checked, errors worded once), ``process``
the ``rerun`` binary as a child process, ``cursor`` the live viewer's time cursor. Outside
``viewer`` and ``blueprints`` rerun is imported only by ``commands.tune`` and
``commands.annotate``, to make the recording (``rr.RecordingStream``; annotate's
``copy_dir`` file sink) that they hand to ``sinks``.
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.viewer.bag_view import BagView, log_bag, log_session, open_logged
    from contact_viewer.viewer.cursor import ViewerCursor, seek_viewer
    from contact_viewer.viewer.generations import GenerationLogger
    from contact_viewer.viewer.predictions import ModelHook, log_predictions
    from contact_viewer.viewer.process import ViewerProcess
    from contact_viewer.viewer.sinks import Output, Sinks
    from contact_viewer.viewer.tune import LiveTune, open_live_tune
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.viewer.bag_view": ("BagView", "log_bag", "log_session", "open_logged"),
        "contact_viewer.viewer.cursor": ("ViewerCursor", "seek_viewer"),
        "contact_viewer.viewer.generations": ("GenerationLogger",),
        "contact_viewer.viewer.predictions": ("ModelHook", "log_predictions"),
        "contact_viewer.viewer.process": ("ViewerProcess",),
        "contact_viewer.viewer.sinks": ("Output", "Sinks"),
        "contact_viewer.viewer.tune": ("LiveTune", "open_live_tune"),
    })

__all__ = [
    "BagView",
    "GenerationLogger",
    "LiveTune",
    "ModelHook",
    "Output",
    "Sinks",
    "ViewerCursor",
    "ViewerProcess",
    "log_bag",
    "log_predictions",
    "log_session",
    "open_live_tune",
    "open_logged",
    "seek_viewer",
]

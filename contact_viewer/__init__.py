"""contact-viewer: inspect and annotate contact-microphone ROS bags in Rerun.

The front door: ``import contact_viewer as cv`` gives each command as the function the CLI
calls, with its typed, frozen settings and what it returns (``cv.view_bags``,
``cv.segment_bags``, ``cv.BagSettings``, ``cv.ReadOptions``, ...), and the library's main
pieces below them (``cv.read_bag``, ``cv.BagData``, ``cv.Segment``, ``cv.write_bag``, ...)::

    from pathlib import Path

    import contact_viewer as cv

    robot = cv.BagSettings(read=cv.ReadOptions(audio_rate=44100, audio_channels=2))
    run = cv.segment_bags([Path("data/robot")], cv.SegmentSettings(session=robot))

Data flows one way, and the packages follow it, bottom to top (the floors of
``tests/test_layers.py``, which also checks this drawing)::

    version, lazy -> errors, units, fsio, stopping -> bag -> streams
        -> signals, segments, synthetic -> labels -> session, config -> model
        -> viewer, blueprints -> annotate -> commands -> cli, __main__, notebook
        -> contact_viewer

A package imports only its own floor or those below. Importing this package is cheap: every
name here is imported from its home module at first use (:mod:`contact_viewer.lazy`), so
``import contact_viewer`` loads neither numpy nor rerun nor torch, and neither does
``contact-viewer --help``.
"""

from contact_viewer.lazy import lazy_names
from contact_viewer.version import __version__

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.bag.roles import TopicOverrides
    from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings, open_annotate
    from contact_viewer.commands.annotate_dataset import DatasetRun, open_dataset
    from contact_viewer.commands.dataset import (
        DatasetCommandSettings,
        DatasetResult,
        DatasetSettings,
        export_dataset,
    )
    from contact_viewer.commands.demo import DemoSettings, ModelDemoRun, ModelDemoSettings, demo, model_demo
    from contact_viewer.commands.embed import EmbedRun, EmbedSettings, embed
    from contact_viewer.commands.evaluate import EvaluateSettings, EvaluationRun, evaluate
    from contact_viewer.commands.executor import ExecutorSettings
    from contact_viewer.commands.failure import Failure
    from contact_viewer.commands.info import InfoResult, InfoSettings, bag_info
    from contact_viewer.commands.labels_io import (
        ExportRun,
        ExportSettings,
        ImportResult,
        ImportSettings,
        export_label_files,
        import_label_file,
    )
    from contact_viewer.commands.params import ApplySettings, ParamsPreview, apply_params, preview_params
    from contact_viewer.commands.progress import Progress
    from contact_viewer.commands.segment import (
        SegmentRun,
        SegmentSettings,
        intervals_text,
        segment_bags,
        summary_table,
    )
    from contact_viewer.commands.segment_batch import BagResult
    from contact_viewer.commands.settings import AnalysisChoice, BagSettings
    from contact_viewer.commands.train import TrainRun, TrainSettings, augment_settings, train
    from contact_viewer.commands.tune import TuneRun, TuneSettings, TuneViewer, open_tune
    from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, ViewResult, view_bags
    from contact_viewer.config import AppConfig, load_config
    from contact_viewer.errors import ContactViewerError
    from contact_viewer.labels.schema import LabelFile
    from contact_viewer.labels.store import load_labels, save_labels
    from contact_viewer.model.augment import AugmentSettings
    from contact_viewer.model.device import EncoderRuntime
    from contact_viewer.model.loading import load_model
    from contact_viewer.model.predict import Predictions, predict_windows
    from contact_viewer.segments.params import PRESETS, SegmentationParams, preset
    from contact_viewer.segments.segment import Segment, SegmentationResult, segment_audio
    from contact_viewer.session.analysis import AnalysisSettings, ForceSettings
    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.settings import SessionSettings
    from contact_viewer.streams.options import ReadOptions
    from contact_viewer.streams.read import read_bag
    from contact_viewer.streams.summary import bag_summary, format_summary
    from contact_viewer.streams.types import AudioStream, BagData, ImageFrame, WrenchStream
    from contact_viewer.synthetic.bag import write_bag
    from contact_viewer.synthetic.spec import BagSpec, BagTruth
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.bag.roles": ("TopicOverrides",),
        "contact_viewer.commands.annotate": ("AnnotateRun", "AnnotateSettings", "open_annotate"),
        "contact_viewer.commands.annotate_dataset": ("DatasetRun", "open_dataset"),
        "contact_viewer.commands.dataset": ("DatasetCommandSettings", "DatasetResult", "DatasetSettings",
                                            "export_dataset"),
        "contact_viewer.commands.demo": ("DemoSettings", "ModelDemoRun", "ModelDemoSettings", "demo",
                                         "model_demo"),
        "contact_viewer.commands.embed": ("EmbedRun", "EmbedSettings", "embed"),
        "contact_viewer.commands.evaluate": ("EvaluateSettings", "EvaluationRun", "evaluate"),
        "contact_viewer.commands.executor": ("ExecutorSettings",),
        "contact_viewer.commands.failure": ("Failure",),
        "contact_viewer.commands.info": ("InfoResult", "InfoSettings", "bag_info"),
        "contact_viewer.commands.labels_io": ("ExportRun", "ExportSettings", "ImportResult", "ImportSettings",
                                              "export_label_files", "import_label_file"),
        "contact_viewer.commands.params": ("ApplySettings", "ParamsPreview", "apply_params",
                                           "preview_params"),
        "contact_viewer.commands.progress": ("Progress",),
        "contact_viewer.commands.segment": ("SegmentRun", "SegmentSettings", "intervals_text", "segment_bags",
                                            "summary_table"),
        "contact_viewer.commands.segment_batch": ("BagResult",),
        "contact_viewer.commands.settings": ("AnalysisChoice", "BagSettings"),
        "contact_viewer.commands.train": ("TrainRun", "TrainSettings", "augment_settings", "train"),
        "contact_viewer.commands.tune": ("TuneRun", "TuneSettings", "TuneViewer", "open_tune"),
        "contact_viewer.commands.view": ("ViewCommandSettings", "ViewResult", "ViewerOutput", "view_bags"),
        "contact_viewer.config": ("AppConfig", "load_config"),
        "contact_viewer.errors": ("ContactViewerError",),
        "contact_viewer.labels.schema": ("LabelFile",),
        "contact_viewer.labels.store": ("load_labels", "save_labels"),
        "contact_viewer.model.augment": ("AugmentSettings",),
        "contact_viewer.model.device": ("EncoderRuntime",),
        "contact_viewer.model.loading": ("load_model",),
        "contact_viewer.model.predict": ("Predictions", "predict_windows"),
        "contact_viewer.segments.params": ("PRESETS", "SegmentationParams", "preset"),
        "contact_viewer.segments.segment": ("Segment", "SegmentationResult", "segment_audio"),
        "contact_viewer.session.analysis": ("AnalysisSettings", "ForceSettings"),
        "contact_viewer.session.bag_session": ("BagSession",),
        "contact_viewer.session.settings": ("SessionSettings",),
        "contact_viewer.streams.options": ("ReadOptions",),
        "contact_viewer.streams.read": ("read_bag",),
        "contact_viewer.streams.summary": ("bag_summary", "format_summary"),
        "contact_viewer.streams.types": ("AudioStream", "BagData", "ImageFrame", "WrenchStream"),
        "contact_viewer.synthetic.bag": ("write_bag",),
        "contact_viewer.synthetic.spec": ("BagSpec", "BagTruth"),
    })

__all__ = [
    "PRESETS",
    "AnalysisChoice",
    "AnalysisSettings",
    "AnnotateRun",
    "AnnotateSettings",
    "AppConfig",
    "ApplySettings",
    "AudioStream",
    "AugmentSettings",
    "BagData",
    "BagResult",
    "BagSession",
    "BagSettings",
    "BagSpec",
    "BagTruth",
    "ContactViewerError",
    "DatasetCommandSettings",
    "DatasetResult",
    "DatasetRun",
    "DatasetSettings",
    "DemoSettings",
    "EmbedRun",
    "EmbedSettings",
    "EncoderRuntime",
    "EvaluateSettings",
    "EvaluationRun",
    "ExecutorSettings",
    "ExportRun",
    "ExportSettings",
    "Failure",
    "ForceSettings",
    "ImageFrame",
    "ImportResult",
    "ImportSettings",
    "InfoResult",
    "InfoSettings",
    "LabelFile",
    "ModelDemoRun",
    "ModelDemoSettings",
    "ParamsPreview",
    "Predictions",
    "Progress",
    "ReadOptions",
    "Segment",
    "SegmentRun",
    "SegmentSettings",
    "SegmentationParams",
    "SegmentationResult",
    "SessionSettings",
    "TopicOverrides",
    "TrainRun",
    "TrainSettings",
    "TuneRun",
    "TuneSettings",
    "TuneViewer",
    "ViewCommandSettings",
    "ViewResult",
    "ViewerOutput",
    "WrenchStream",
    "__version__",
    "apply_params",
    "augment_settings",
    "bag_info",
    "bag_summary",
    "demo",
    "embed",
    "evaluate",
    "export_dataset",
    "export_label_files",
    "format_summary",
    "import_label_file",
    "intervals_text",
    "load_config",
    "load_labels",
    "load_model",
    "model_demo",
    "open_annotate",
    "open_dataset",
    "open_tune",
    "predict_windows",
    "preset",
    "preview_params",
    "read_bag",
    "save_labels",
    "segment_audio",
    "segment_bags",
    "summary_table",
    "train",
    "view_bags",
    "write_bag",
]

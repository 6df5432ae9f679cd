"""One library function per command, typed settings in, what it made out.

Scripts and notebooks call these (``import contact_viewer as cv`` gives the same names, and
``cv.train``, ``cv.evaluate``, ``cv.embed``, ``cv.demo``, whose modules here share their
names); ``contact_viewer.cli`` only turns the command line into their settings, calls one of
them and prints what it returns. Nothing here reads ``argparse`` or ``sys.argv``. Shared by
the commands: ``settings`` (``BagSettings``: reading, analysis, labels folder),
``executor`` (per-bag work in this process, local processes or on Dask), ``progress`` (the
one reporter), ``failure`` (a bag that failed, and the exit status).
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.commands.annotate import AnnotateRun, AnnotateSettings, open_annotate
    from contact_viewer.commands.annotate_dataset import DatasetRun, open_dataset
    from contact_viewer.commands.dataset import (
        DatasetCommandSettings,
        DatasetResult,
        DatasetSettings,
        export_dataset,
    )
    from contact_viewer.commands.demo import DemoSettings, ModelDemoRun, ModelDemoSettings, model_demo
    from contact_viewer.commands.embed import EmbedRun, EmbedSettings
    from contact_viewer.commands.evaluate import EvaluateSettings, EvaluationRun
    from contact_viewer.commands.executor import ExecutorSettings, map_bags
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
    from contact_viewer.commands.train import TrainRun, TrainSettings, augment_settings
    from contact_viewer.commands.tune import TuneRun, TuneSettings, TuneViewer, open_tune
    from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, ViewResult, view_bags
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.commands.annotate": ("AnnotateRun", "AnnotateSettings", "open_annotate"),
        "contact_viewer.commands.annotate_dataset": ("DatasetRun", "open_dataset"),
        "contact_viewer.commands.dataset": ("DatasetCommandSettings", "DatasetResult", "DatasetSettings",
                                            "export_dataset"),
        "contact_viewer.commands.demo": ("DemoSettings", "ModelDemoRun", "ModelDemoSettings", "model_demo"),
        "contact_viewer.commands.embed": ("EmbedRun", "EmbedSettings"),
        "contact_viewer.commands.evaluate": ("EvaluateSettings", "EvaluationRun"),
        "contact_viewer.commands.executor": ("ExecutorSettings", "map_bags"),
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
        "contact_viewer.commands.train": ("TrainRun", "TrainSettings", "augment_settings"),
        "contact_viewer.commands.tune": ("TuneRun", "TuneSettings", "TuneViewer", "open_tune"),
        "contact_viewer.commands.view": ("ViewCommandSettings", "ViewResult", "ViewerOutput", "view_bags"),
    })

__all__ = [
    "AnalysisChoice",
    "AnnotateRun",
    "AnnotateSettings",
    "ApplySettings",
    "BagResult",
    "BagSettings",
    "DatasetCommandSettings",
    "DatasetResult",
    "DatasetRun",
    "DatasetSettings",
    "DemoSettings",
    "EmbedRun",
    "EmbedSettings",
    "EvaluateSettings",
    "EvaluationRun",
    "ExecutorSettings",
    "ExportRun",
    "ExportSettings",
    "Failure",
    "ImportResult",
    "ImportSettings",
    "InfoResult",
    "InfoSettings",
    "ModelDemoRun",
    "ModelDemoSettings",
    "ParamsPreview",
    "Progress",
    "SegmentRun",
    "SegmentSettings",
    "TrainRun",
    "TrainSettings",
    "TuneRun",
    "TuneSettings",
    "TuneViewer",
    "ViewCommandSettings",
    "ViewResult",
    "ViewerOutput",
    "apply_params",
    "augment_settings",
    "bag_info",
    "export_dataset",
    "export_label_files",
    "import_label_file",
    "intervals_text",
    "map_bags",
    "model_demo",
    "open_annotate",
    "open_dataset",
    "open_tune",
    "preview_params",
    "segment_bags",
    "summary_table",
    "view_bags",
]

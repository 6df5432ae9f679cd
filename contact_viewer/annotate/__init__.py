"""``contact-viewer annotate``: the Rerun web viewer and the tune session's controls in one page.

* :mod:`~contact_viewer.annotate.controller`: the page's actions (parameters, edits at a time,
  undo, redo, save) run on the tune session (``viewer.tune.LiveTune``: the same
  ``session.tuning.TuningSession``, history and label file as ``contact-viewer tune``) and
  the page's state as JSON;
* :mod:`~contact_viewer.annotate.strip`: the data of the aligned editing strip (JSON and a
  PNG of the mel spectrogram);
* :mod:`~contact_viewer.annotate.dataset`: the dataset page's table (``annotate DIR``), from
  label files and the summary cache only;
* :mod:`~contact_viewer.annotate.evaluation`: an evaluation folder's predictions read back,
  for the prediction and error lanes;
* :mod:`~contact_viewer.annotate.assets`: the web viewer's JavaScript and WebAssembly (from
  the ``rerun-notebook`` package);
* :mod:`~contact_viewer.annotate.server`: the page server (127.0.0.1, a token in every URL).

The page (``static/``) embeds the web viewer (the notebook widget's ``widget.js`` driven by
a small model shim), which reads the recording from a gRPC server on 127.0.0.1 and tells
the page where its time cursor is. Nothing here imports rerun: ``commands.annotate`` makes
the recording and serves it. One editor a label file: the page takes
:mod:`contact_viewer.session.edit_lock` as ``tune`` does.
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.annotate.assets import viewer_static_dir
    from contact_viewer.annotate.controller import AnnotatePage
    from contact_viewer.annotate.dataset import BagRow, DatasetTable
    from contact_viewer.annotate.evaluation import Evaluation, read_evaluation
    from contact_viewer.annotate.server import AnnotateServer
    from contact_viewer.annotate.strip import StripData
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.annotate.assets": ("viewer_static_dir",),
        "contact_viewer.annotate.controller": ("AnnotatePage",),
        "contact_viewer.annotate.dataset": ("BagRow", "DatasetTable"),
        "contact_viewer.annotate.evaluation": ("Evaluation", "read_evaluation"),
        "contact_viewer.annotate.server": ("AnnotateServer",),
        "contact_viewer.annotate.strip": ("StripData",),
    })

__all__ = [
    "AnnotatePage",
    "AnnotateServer",
    "BagRow",
    "DatasetTable",
    "Evaluation",
    "StripData",
    "read_evaluation",
    "viewer_static_dir",
]

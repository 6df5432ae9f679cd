"""One bag as one object, Rerun-free: its reading, timebase, analysis, label file and tuning.

``bag_session.BagSession`` reads a bag once and gives its ``timebase.Timebase`` (the only bag ns
<-> seconds from the bag's start <-> audio sample conversion), its analysis (``analysis``:
class, denoising, segments, force check), its label file (``label_file``: find, load, check
against the reading, save; ``edit_lock``: one editor a label file) and its window plan
(``windows``). ``tuning`` is the undoable tune session on it, ``change_words`` says each change
in words, ``split`` is the validation split rule and ``summary_cache`` keeps a folder's
per-bag summaries for the dataset page. ``settings.SessionSettings`` is what a session needs besides the bag.
"""

from contact_viewer.lazy import lazy_names

TYPE_CHECKING = False
if TYPE_CHECKING:
    from contact_viewer.session.analysis import (
        Analysis,
        AnalysisSettings,
        ForceCheck,
        ForceSettings,
        analyze,
        force_check,
    )
    from contact_viewer.session.bag_session import BagSession
    from contact_viewer.session.edit_lock import EditLock, lock_holder, take_edit_lock
    from contact_viewer.session.label_file import CheckedLabels, StoredLabels, check_labels, find_label_file
    from contact_viewer.session.settings import LABEL_POLICIES, SessionSettings
    from contact_viewer.session.split import split_groups
    from contact_viewer.session.summary_cache import SummaryCache
    from contact_viewer.session.timebase import Timebase
    from contact_viewer.session.tuning import TuneChange, TuningSession, prepare_tuning
    from contact_viewer.session.windows import WindowPlan, plan_bag_windows
else:
    __getattr__, __dir__ = lazy_names(__name__, {
        "contact_viewer.session.analysis": ("Analysis", "AnalysisSettings", "ForceCheck", "ForceSettings",
                                            "analyze", "force_check"),
        "contact_viewer.session.bag_session": ("BagSession",),
        "contact_viewer.session.edit_lock": ("EditLock", "lock_holder", "take_edit_lock"),
        "contact_viewer.session.label_file": ("CheckedLabels", "StoredLabels", "check_labels",
                                              "find_label_file"),
        "contact_viewer.session.settings": ("LABEL_POLICIES", "SessionSettings"),
        "contact_viewer.session.split": ("split_groups",),
        "contact_viewer.session.summary_cache": ("SummaryCache",),
        "contact_viewer.session.timebase": ("Timebase",),
        "contact_viewer.session.tuning": ("TuneChange", "TuningSession", "prepare_tuning"),
        "contact_viewer.session.windows": ("WindowPlan", "plan_bag_windows"),
    })

__all__ = [
    "LABEL_POLICIES",
    "Analysis",
    "AnalysisSettings",
    "BagSession",
    "CheckedLabels",
    "EditLock",
    "ForceCheck",
    "ForceSettings",
    "SessionSettings",
    "StoredLabels",
    "SummaryCache",
    "Timebase",
    "TuneChange",
    "TuningSession",
    "WindowPlan",
    "analyze",
    "check_labels",
    "find_label_file",
    "force_check",
    "lock_holder",
    "plan_bag_windows",
    "prepare_tuning",
    "split_groups",
    "take_edit_lock",
]

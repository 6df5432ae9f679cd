"""One bag as one object: its reading, timebase, analysis, label file and tuning, Rerun-free."""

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

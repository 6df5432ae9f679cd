"""How many labelled windows of each class a model is trained on, and what is too few.

A model trained without a single window of a class never predicts it, and ``evaluate`` then
shows that class all wrong with no hint why; a handful of windows (a few seconds of one
recording) is not much better. ``train`` therefore refuses a class with no training window
(unless forced: ``--allow-missing-class``) and warns about one with fewer than
:data:`MIN_CLASS_WINDOWS`; both land in ``training.json`` (``class_windows``,
``class_warnings``), and ``evaluate`` repeats the warnings as notes of its report.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence

from contact_viewer.model.frozen import BagExamples

#: Fewer training windows of a class than this is a warning: at the default 0.8 s windows
#: every 0.4 s, 10 windows are about 4 s of one contact class, a single short touch or two.
MIN_CLASS_WINDOWS = 10


def class_windows(examples: Iterable[BagExamples], classes: Sequence[str],
                  bags: Collection[str] | None = None) -> dict[str, int]:
    """Labelled windows per class (every class of ``classes``, 0 when none) over
    ``examples``, only those of ``bags`` (bag ids) when given."""
    counts = dict.fromkeys(classes, 0)
    for ex in examples:
        if bags is not None and ex.bag_id not in bags:
            continue
        for w in ex.windows:
            if w.truth in counts:
                counts[w.truth] += 1
    return counts


def missing_classes(counts: dict[str, int]) -> list[str]:
    """The classes with no window."""
    return [c for c, n in counts.items() if n == 0]


def class_warnings(counts: dict[str, int], *, where: str = "training",
                   minimum: int = MIN_CLASS_WINDOWS) -> list[str]:
    """One sentence per class with fewer than ``minimum`` windows in ``counts``: ``only 3
    trunk windows in training (fewer than 10): its figures rest on very little``, or ``no
    trunk window in training: the model never predicts trunk``."""
    out = []
    for c, n in counts.items():
        if n == 0:
            out.append(f"no {c} window in {where}: the model cannot predict {c}, and "
                       f"evaluate shows every {c} window wrong")
        elif n < minimum:
            out.append(f"only {n} {c} window{'s' if n != 1 else ''} in {where} (fewer than "
                       f"{minimum}): what it learned of {c} rests on very little")
    return out

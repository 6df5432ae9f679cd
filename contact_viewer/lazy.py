"""Names a package gives without importing their modules before first use (PEP 562).

A package whose modules are heavy (rerun, rosbags, numpy, the whole command stack) lists its
public names in ``__all__``, imports them under ``TYPE_CHECKING`` (so mypy and editors see
them) and, at run time, makes its ``__getattr__`` and ``__dir__`` with :func:`lazy_names`
from the same names grouped by the module that defines them::

    TYPE_CHECKING = False
    if TYPE_CHECKING:
        from contact_viewer.bag.open import OpenedBag, open_bag
    else:
        __getattr__, __dir__ = lazy_names(__name__, {
            "contact_viewer.bag.open": ("OpenedBag", "open_bag"),
        })
    __all__ = ["OpenedBag", "open_bag"]

``pkg.open_bag`` imports ``contact_viewer.bag.open`` at first use and keeps the value in the
package, so later look-ups are plain attribute reads. ``TYPE_CHECKING = False`` instead of
``typing.TYPE_CHECKING`` keeps ``typing`` out of ``import contact_viewer`` (mypy treats any
name ``TYPE_CHECKING`` as true). tests/test_front_door.py keeps the import block, the table
and ``__all__`` equal, and no lazy name the name of a submodule (which importing the
submodule would replace).
"""

from __future__ import annotations

import importlib
import sys

TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Callable, Mapping


def lazy_names(package: str, homes: Mapping[str, tuple[str, ...]]
               ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package``.

    Args:
        package: the package's ``__name__`` (already in ``sys.modules``, as it is while its
            ``__init__`` runs).
        homes: absolute module name -> the names it defines that the package gives.
    """
    where = {name: module for module, names in homes.items() for name in names}
    namespace = sys.modules[package].__dict__

    def getattr_(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted({*namespace, *where})

    return getattr_, dir_

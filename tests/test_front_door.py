"""The front door (issue 18): ``import contact_viewer as cv`` gives the commands, their settings
and the library's main pieces, each the very object of its home module; every package lists its
public names in ``__all__`` and each of them resolves; importing the package stays cheap (its
names are imported at first use, ``contact_viewer.lazy``)."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import pkgutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

import contact_viewer as cv
from contact_viewer.lazy import lazy_names

PACKAGE_DIR = Path(cv.__file__).resolve().parent
ROOT = PACKAGE_DIR.parent
#: Every package of contact_viewer, by its dotted name.
PACKAGES = sorted(".".join(p.parent.relative_to(ROOT).parts)
                  for p in PACKAGE_DIR.rglob("__init__.py"))
#: What ``import contact_viewer`` must not load (nor ``contact-viewer --help``, test_startup).
HEAVY = ("numpy", "rerun", "torch", "transformers", "timm", "rosbags", "scipy", "librosa")


def _init(package: str) -> Path:
    return ROOT.joinpath(*package.split("."), "__init__.py")


def _lazy_table(package: str) -> tuple[set[tuple[str, str]], set[tuple[str, str]]] | None:
    """(the names imported under ``if TYPE_CHECKING:``, the names given to ``lazy_names``),
    each as (module, name) pairs; None for a package without lazy names."""
    tree = ast.parse(_init(package).read_text(encoding="utf-8"))
    typed: set[tuple[str, str]] = set()
    lazy: set[tuple[str, str]] | None = None
    for node in tree.body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) \
                and node.test.id == "TYPE_CHECKING":
            typed |= {(imp.module or "", alias.name) for imp in node.body
                      if isinstance(imp, ast.ImportFrom) for alias in imp.names}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "lazy_names":
            table = ast.literal_eval(node.args[1])
            lazy = {(module, name) for module, names in table.items() for name in names}
    return None if lazy is None else (typed, lazy)


#: The packages that give names lazily.
LAZY = [p for p in PACKAGES if _lazy_table(p) is not None]


def _home(name: str) -> str:
    found = _lazy_table("contact_viewer")
    assert found is not None
    return next(module for module, n in found[1] if n == name)


def test_packages_found() -> None:
    assert {"contact_viewer", "contact_viewer.bag", "contact_viewer.commands",
            "contact_viewer.labels.formats", "contact_viewer.viewer"} <= set(PACKAGES)
    assert {"contact_viewer", "contact_viewer.commands", "contact_viewer.viewer"} <= set(LAZY)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_name_in_all_resolves(package: str) -> None:
    module = importlib.import_module(package)
    names = vars(module).get("__all__")
    assert names, f"{package} has no __all__"
    assert len(names) == len(set(names)), f"{package}.__all__ repeats a name"
    for name in names:
        value = getattr(module, name)
        assert not isinstance(value, ModuleType), f"{package}.{name} is a module"
    assert set(names) <= set(dir(module))


@pytest.mark.parametrize("package", PACKAGES)
def test_no_public_name_is_a_submodule(package: str) -> None:
    """Importing ``pkg.name`` would replace the lazy (or re-exported) ``pkg.name`` with the
    module: ``commands.train`` stays the module, ``cv.train`` the command."""
    module = importlib.import_module(package)
    submodules = {m.name for m in pkgutil.iter_modules(module.__path__)}
    assert set(module.__all__) & submodules == set()


@pytest.mark.parametrize("package", LAZY)
def test_lazy_names_are_what_mypy_sees(package: str) -> None:
    """The ``lazy_names`` table is the ``TYPE_CHECKING`` import block, name for name, and all
    of it is in ``__all__``."""
    found = _lazy_table(package)
    assert found is not None
    typed, lazy = found
    assert typed == lazy
    assert {name for _, name in lazy} <= set(importlib.import_module(package).__all__)


@pytest.mark.parametrize("name", [n for n in cv.__all__ if n != "__version__"])
def test_front_door_name_is_its_home_modules_object(name: str) -> None:
    home = _home(name)
    value = getattr(cv, name)
    assert value is getattr(importlib.import_module(home), name)
    if isinstance(value, type) or callable(value):
        assert value.__module__ == home, f"{name} is defined in {value.__module__}, not {home}"
    # where its own package gives it too, that is the same object
    package = importlib.import_module(home.rpartition(".")[0])
    if name in getattr(package, "__all__", ()):
        assert getattr(package, name) is value


def test_front_door_has_what_the_cli_calls() -> None:
    """Every name the command line imports from ``contact_viewer.commands`` (the command
    functions, their settings and printers) is a front-door name, and one of ``commands``
    unless a module of ``commands`` has that name (``commands.train`` the module)."""
    commands = importlib.import_module("contact_viewer.commands")
    submodules = {m.name for m in pkgutil.iter_modules(commands.__path__)}
    called = {alias.name for path in (PACKAGE_DIR / "cli").glob("*.py")
              for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
              if isinstance(node, ast.ImportFrom) and node.module
              and node.module.startswith("contact_viewer.commands.") for alias in node.names}
    assert len(called) > 20
    assert called - set(cv.__all__) == set()
    assert called - submodules - set(commands.__all__) == set()


def test_import_is_cheap() -> None:
    code = ("import sys, contact_viewer\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
            "print(sorted(m for m in sys.modules if m.startswith('contact_viewer')))\n"
            "print('view_bags' in dir(contact_viewer))")
    heavy, ours, listed = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                         text=True, check=True).stdout.splitlines()
    assert heavy == "[]", f"import contact_viewer imported {heavy}"
    assert ours == "['contact_viewer', 'contact_viewer.lazy', 'contact_viewer.version']"
    assert listed == "True"  # dir() lists the lazy names before any is imported


def test_first_use_imports_the_home_module_once() -> None:
    code = ("import sys, contact_viewer as cv\n"
            "first = cv.ReadOptions\n"
            "print('contact_viewer.streams.options' in sys.modules, 'ReadOptions' in vars(cv),"
            " 'rerun' in sys.modules, cv.ReadOptions is first)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "True True False True"


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="module 'contact_viewer' has no attribute 'nope'"):
        cv.nope  # type: ignore[attr-defined]  # noqa: B018
    assert not hasattr(importlib.import_module("contact_viewer.commands"), "train_model")


def test_lazy_names_keeps_the_value(tmp_path: Path) -> None:
    (tmp_path / "lazyprobe").mkdir()
    (tmp_path / "lazyprobe" / "__init__.py").write_text("")
    (tmp_path / "lazyprobe" / "home.py").write_text("VALUE = object()\n")
    sys.path.insert(0, str(tmp_path))
    try:
        package = importlib.import_module("lazyprobe")
        get, listed = lazy_names("lazyprobe", {"lazyprobe.home": ("VALUE",)})
        assert "VALUE" in listed() and "lazyprobe.home" not in sys.modules
        value = get("VALUE")
        assert value is sys.modules["lazyprobe.home"].VALUE
        assert vars(package)["VALUE"] is value
        with pytest.raises(AttributeError, match="'lazyprobe' has no attribute 'OTHER'"):
            get("OTHER")
    finally:
        sys.path.remove(str(tmp_path))
        for name in ("lazyprobe", "lazyprobe.home"):
            sys.modules.pop(name, None)

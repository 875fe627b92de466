"""Build scpg's API reference with pdoc (offline), and check every reference to ``scpg.…`` in it.

``python docs/api.py --out out/api`` (``make docs``) renders every public module of the package from its
docstrings (numpydoc) into HTML, then checks that every name written as ``scpg.…`` in a backticked span
(a docstring's ``:class:`~scpg.model.Network``` or ````scpg.lowering````, a page's ```scpg.results```) names
something that exists: a module, or an attribute reached from one. A broken reference is printed as
``where: name`` and the exit status is 1. ``--check-only`` skips the rendering.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import inspect
import pkgutil
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A name inside backticks, optionally behind an RST role and its ``~``: ``scpg.a.b``.
REFERENCE = re.compile(r"`+(?::?\w+:`)?~?(scpg(?:\.\w+)+)")
#: Modules not rendered: the ahead-of-time build's generated extension.
PRIVATE = re.compile(r"(^|\.)_")


def entry_point_groups() -> set[str]:
    """The ``scpg.*`` entry-point groups of pyproject.toml (``scpg.robots`` names a group, not a module)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return {g for g in project.get("entry-points", {}) if g.startswith("scpg.")}


def public_modules() -> list[str]:
    """Every importable module of the package whose dotted name has no part starting with ``_``."""
    import scpg

    names = ["scpg"]
    for info in pkgutil.walk_packages(scpg.__path__, "scpg."):
        if not PRIVATE.search(info.name.removeprefix("scpg")):
            names.append(info.name)
    return sorted(names)


def module_found(name: str) -> bool:
    """Whether the import system finds a module ``name`` (without importing it)."""
    try:
        return importlib.util.find_spec(name) is not None
    except ImportError:         # its parent is not a package
        return False


def resolves(name: str) -> bool:
    """Whether ``name`` is a module, or an attribute chain from the longest importable module prefix."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            if cut == len(parts) and module_found(name):
                return True      # a module that loads only after a library of its own (scpg._aot_robot: MuJoCo's)
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def references(text: str) -> list[str]:
    """The ``scpg.…`` names that ``text`` writes in backticks, trailing dots dropped."""
    return [m.group(1).rstrip(".") for m in REFERENCE.finditer(text)]


def broken_in_pages(pages: list[Path]) -> list[tuple[str, str]]:
    """``(page, name)`` for every backticked ``scpg.…`` name of the hand-written pages that does not exist."""
    groups = entry_point_groups()
    return [(str(p.relative_to(ROOT)), n) for p in pages for n in references(p.read_text())
            if n not in groups and not resolves(n)]


def broken_in_docstrings(modules: list[str]) -> list[tuple[str, str]]:
    """``(object, name)`` for every backticked ``scpg.…`` name of a docstring that does not exist."""
    groups, broken = entry_point_groups(), []
    for module_name in modules:
        module = importlib.import_module(module_name)
        owned = [(module_name, module)] + [
            (f"{module_name}.{k}", v) for k, v in vars(module).items()
            if (inspect.isclass(v) or inspect.isfunction(v)) and getattr(v, "__module__", None) == module_name]
        for where, obj in list(owned):
            if inspect.isclass(obj):
                owned += [(f"{where}.{k}", v) for k, v in vars(obj).items() if inspect.isfunction(v)]
        for where, obj in owned:
            for name in references(inspect.getdoc(obj) or ""):
                if name not in groups and not resolves(name):
                    broken.append((where, name))
    return broken


def hand_written_pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "out" / "api"), help="folder for the HTML reference")
    parser.add_argument("--check-only", action="store_true", help="check the references, render nothing")
    args = parser.parse_args(argv)
    modules = public_modules()
    if not args.check_only:
        import warnings

        import pdoc
        import pdoc.render

        for name in modules:      # the lazy names of a package's __all__ (a fast import) become attributes
            module = importlib.import_module(name)
            for attr in getattr(module, "__all__", ()):
                setattr(module, attr, getattr(module, attr))
        pdoc.render.configure(docformat="numpy", show_source=False, search=True,
                              footer_text="scpg API reference (pdoc, from the docstrings)")
        with warnings.catch_warnings(record=True) as caught:   # pdoc warns where a name does not resolve
            warnings.simplefilter("always")
            pdoc.pdoc("scpg", *(f"!{re.escape(m)}" for m in ("scpg._aot",)), output_directory=Path(args.out))
        for w in caught:
            print(f"pdoc: {w.message}", file=sys.stderr)
        print(f"API reference of {len(modules)} modules in {args.out}/index.html")
    broken = broken_in_docstrings(modules) + broken_in_pages(hand_written_pages())
    for where, name in broken:
        print(f"broken reference: {where}: {name}", file=sys.stderr)
    return 1 if broken or (not args.check_only and caught) else 0


if __name__ == "__main__":
    sys.exit(main())

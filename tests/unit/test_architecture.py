"""The architecture as a test: the parts of docs/architecture.json, what imports what, and the nevers.

Every ``import`` of an ``scpg`` module anywhere in a source file (at the top or inside a
function) is an edge from the importing file's part to the imported module's part. The
drawing must be complete (each edge between two parts is a declared arrow, or an edge to a part every
part may import, the ``implicit`` ones: Ground) and no edge may be a declared *never*. It is a design,
not a transcription: at most :data:`MAX_ARROWS` arrows. docs/architecture.md draws the same file.
"""

from __future__ import annotations

import ast
import json
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
#: The drawing stays readable: at most this many arrows (the implicit ones to Ground not drawn).
MAX_ARROWS = 55


@lru_cache(maxsize=1)
def load() -> dict:
    return json.loads((ROOT / "docs" / "architecture.json").read_text())


def allowed_arrows() -> set[tuple[str, str]]:
    """The drawn arrows, and every part's arrow to each implicit part."""
    d = load()
    implicit = {(p, g) for p in d["parts"] for g in d.get("implicit", ()) if p != g}
    return {tuple(a) for a in d["arrows"]} | implicit


def part_of(path: str) -> str | None:
    """The part whose ``is`` entry (a file, or a folder ending in '/') matches ``path`` most narrowly."""
    best, length = None, -1
    for name, part in load()["parts"].items():
        for entry in part["is"]:
            hit = path.startswith(entry) if entry.endswith("/") else path == entry
            if hit and len(entry) > length:
                best, length = name, len(entry)
    return best


def module_file(module: str) -> str | None:
    """The source file of ``scpg.x.y`` (a module or a package's ``__init__``), relative to the root."""
    base = SRC / Path(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.exists():
            return str(candidate.relative_to(ROOT))
    return None


def imported_modules(path: Path) -> list[tuple[str, int]]:
    """``(module, line)`` of every scpg import in ``path``; ``from a import b`` also yields ``a.b`` (a submodule)."""
    rel = path.relative_to(SRC).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out.append((base, node.lineno))
            out += [(f"{base}.{alias.name}", node.lineno) for alias in node.names]
    return [(m, line) for m, line in out if m == "scpg" or m.startswith("scpg.")]


def source_files() -> list[Path]:
    return sorted((SRC / "scpg").rglob("*.py"))


@lru_cache(maxsize=1)
def part_edges() -> dict[tuple[str, str], list[str]]:
    """(from part, to part) -> ``file:line`` of each import between two different parts."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in source_files():
        here = part_of(str(path.relative_to(ROOT)))
        for module, line in imported_modules(path):
            target = module_file(module)
            there = part_of(target) if target else None
            if target and here != there:
                edges.setdefault((here, there), []).append(f"{path.relative_to(ROOT)}:{line}")
    return edges


def test_every_source_file_belongs_to_a_part():
    loose = [str(p.relative_to(ROOT)) for p in source_files() if part_of(str(p.relative_to(ROOT))) is None]
    assert loose == [], f"files in no part of docs/architecture.json: {loose}"


def test_parts_name_files_that_exist():
    for name, part in load()["parts"].items():
        for entry in part["is"]:
            assert (ROOT / entry).exists(), f"part {name} names {entry}, which does not exist"


@pytest.mark.parametrize("never", load()["never"], ids=lambda n: f"{n[0]}-not-{n[1]}")
def test_no_never_is_broken(never):
    source, target, why = never
    where = part_edges().get((source, target), [])
    assert where == [], f"{source} must never import {target} ({why}); it does at {', '.join(where)}"


def test_the_drawing_is_complete():
    """Each import between parts is a declared arrow, so docs/architecture.md shows what the code does."""
    arrows = allowed_arrows()
    undeclared = {f"{a} -> {b}": where[:3] for (a, b), where in part_edges().items() if (a, b) not in arrows}
    assert undeclared == {}, f"imports between parts that docs/architecture.json does not draw: {undeclared}"


def test_no_declared_never_is_also_an_arrow():
    arrows = allowed_arrows()
    both = [n[:2] for n in load()["never"] if tuple(n[:2]) in arrows]
    assert both == []


def test_the_parser_sees_a_function_level_import():
    """The check can fail: calibration imports the registry inside ``run_batch`` only, and that is an edge."""
    modules = [m for m, _ in imported_modules(SRC / "scpg" / "experiments" / "calibration" / "objective.py")]
    assert "scpg.backends.registry" in modules
    assert "src/scpg/experiments/calibration/objective.py" in " ".join(part_edges()[("Experiments", "Seam")])


def test_the_document_shows_every_part_and_never():
    text = (ROOT / "docs" / "architecture.md").read_text()
    for name in load()["parts"]:
        assert f"| {name} |" in text, f"docs/architecture.md does not list part {name}"
    for source, target, why in load()["never"]:
        assert f"| {source} | {target} | {why} |" in text, f"docs/architecture.md lacks the never {source} -> {target}"


def test_every_arrow_is_an_import():
    """The drawing shows nothing the code does not do: each declared arrow is used by some import."""
    unused = [a for a in load()["arrows"] if tuple(a) not in part_edges()]
    assert unused == [], f"arrows of docs/architecture.json that no import uses: {unused}"


def test_the_drawing_is_a_design():
    """Readable: at most MAX_ARROWS arrows, none drawn to an implicit part, and the controller a part of its own
    that never imports the rest of the robot (no circle between the controller and the walk's records)."""
    d = load()
    assert len(d["arrows"]) <= MAX_ARROWS
    assert not [a for a in d["arrows"] if a[1] in d["implicit"]]
    assert "src/scpg/robot/control/" in d["parts"]["Control"]["is"]
    assert ["Control", "Robot"] in [n[:2] for n in d["never"]]


def test_the_house_has_no_circle():
    """No two parts import each other (an arrow both ways is a circle, whatever the drawing says)."""
    edges = set(part_edges())
    assert sorted((a, b) for a, b in edges if (b, a) in edges and a < b) == []

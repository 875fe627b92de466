"""The names the documentation gives exist: every ``scpg.…`` written in backticks, in a hand-written page or a
docstring, is a module or an attribute of one (docs/api.py, which ``make docs`` runs after pdoc)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def api():
    spec = importlib.util.spec_from_file_location("scpg_docs_api", ROOT / "docs" / "api.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_scpg_name_the_pages_give_exists(api):
    pages = api.hand_written_pages()
    assert len(pages) > 5 and sum(len(api.references(p.read_text())) for p in pages) > 20
    assert api.broken_in_pages(pages) == []


def test_every_scpg_name_a_docstring_gives_exists(api):
    modules = api.public_modules()
    assert "scpg.model.network" in modules and not any(m.startswith("scpg._") for m in modules)
    assert api.broken_in_docstrings(modules) == []


def test_a_broken_name_is_found(api, tmp_path, monkeypatch):
    page = tmp_path / "page.md"
    page.write_text("Use `scpg.model.network.Network`, :func:`~scpg.lowering.lower` and ``scpg.model.nothing_here``; "
                    "`scpg.robots` is an entry-point group.\n")
    assert api.references(page.read_text()) == ["scpg.model.network.Network", "scpg.lowering.lower",
                                                "scpg.model.nothing_here", "scpg.robots"]
    groups = api.entry_point_groups()
    assert "scpg.robots" in groups
    monkeypatch.setattr(api, "ROOT", tmp_path)      # the page's path is given relative to the root
    monkeypatch.setattr(api, "entry_point_groups", lambda: groups)
    assert api.broken_in_pages([page]) == [("page.md", "scpg.model.nothing_here")]


def test_pdoc_renders_a_module_with_its_cross_references(tmp_path):
    pytest.importorskip("pdoc")
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="numpy", show_source=False, search=False)
    pdoc.pdoc("scpg.model.network", output_directory=tmp_path)
    html = (tmp_path / "scpg" / "model" / "network.html").read_text()
    assert "class Network" in html or 'id="Network"' in html
    assert "LIFParameters" in html


def test_a_module_that_imports_only_after_its_library_exists_and_a_made_up_one_does_not(api, tmp_path, monkeypatch):
    """A module the import system finds counts even where importing it alone fails (``scpg._aot_robot`` needs
    MuJoCo's library loaded first); a name under a module that is not a package does not."""
    (tmp_path / "needs_a_library.py").write_text("raise ImportError('undefined symbol: mj_step')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert api.resolves("needs_a_library") and not api.resolves("needs_no_such_module")
    assert not api.resolves("scpg.jit.no_such_name") and api.resolves("scpg.jit.compiled")

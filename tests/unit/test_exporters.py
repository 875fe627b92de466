"""Network formats are registered beside their implementation and found by name, as backends are."""

from __future__ import annotations

import importlib.metadata as md
import json

import numpy as np
import pytest

from scpg.errors import ConfigError
from scpg.neuromorphic import exporters


def test_the_builtin_formats_are_the_entry_points():
    points = {ep.name: ep.value for ep in md.entry_points(group=exporters.ENTRY_POINT_GROUP)}
    assert points == exporters.BUILTIN
    assert exporters.available_formats() == ["nir"] and exporters.readable() == ["nir"]


def test_an_unknown_format_or_option_names_the_allowed_ones():
    with pytest.raises(ConfigError, match="format = 'hdf9' is not allowed; allowed: 'nir'"):
        exporters.exporter("hdf9")
    with pytest.raises(ConfigError, match="receptors = 'both' is not allowed; allowed: 'split', 'merged'"):
        exporters.exporter("nir").write("x.nir", None, None, receptors="both")
    with pytest.raises(ConfigError, match="colour is not an option of format 'nir'"):
        exporters.exporter("nir").write("x.nir", None, None, colour="red")


def _write_pairs(path, network, connections):
    """A plug-in format: every projection's (pre, post) pairs as JSON."""
    path.write_text(json.dumps([[c.projection.label, c.pre.tolist(), c.post.tolist()] for c in connections]))
    return path


PAIRS = exporters.ExporterSpec("pairs", __name__, "_write_pairs", None, ".json", says="pairs as JSON")


def test_a_plugged_in_format_is_listed_and_written_by_scpg_export(monkeypatch, tmp_path, capsys):
    from scpg.cli import main
    from scpg.instantiation import RunSeeds, build_connections
    from scpg.model import paper_network

    real = md.entry_points
    ep = md.EntryPoint("pairs", f"{__name__}:PAIRS", exporters.ENTRY_POINT_GROUP)
    monkeypatch.setattr(md, "entry_points", lambda **kw: list(real(**kw)) + [ep]
                        if kw.get("group") == exporters.ENTRY_POINT_GROUP else real(**kw))
    exporters.REGISTRY.clear_cache()
    try:
        assert exporters.available_formats() == ["nir", "pairs"] and exporters.readable() == ["nir"]
        with pytest.raises(SystemExit):
            main(["export", "--help"])
        assert "pairs: pairs as JSON" in capsys.readouterr().out.replace("\n", " ").replace("  ", " ")
        out = tmp_path / "net.json"
        assert main(["export", "--format", "pairs", "--preset", "paper", "--seed", "3", "--out", str(out),
                     "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["format"] == "pairs"
        written = json.loads(out.read_text())
        drawn = build_connections(paper_network(), RunSeeds.from_seed(3).connectivity)
        assert len(written) == len(drawn.lists)
        for c, (label, pre, post) in zip(drawn, written):
            assert label == c.projection.label and np.array_equal(pre, c.pre) and np.array_equal(post, c.post)
        with pytest.raises(ConfigError, match="format = 'pairs' cannot be read back; allowed: nir"):
            exporters.exporter("pairs").read(out)
    finally:
        monkeypatch.undo()
        exporters.REGISTRY.clear_cache()
    assert exporters.available_formats() == ["nir"]

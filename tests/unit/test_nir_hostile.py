"""A hostile NIR file is one ConfigError: never a hang, a traceback or an allocation it cannot hold.

Files are made by mutating a valid export with h5py (a node removed, a value made NaN, a node's type
changed, an array declared huge but never written, bytes cut or overwritten) and by hypothesis.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytest.importorskip("nir", reason="nir is not installed (pip install 'scpg[nir]')")
import h5py  # noqa: E402

from scpg.errors import ConfigError  # noqa: E402
from scpg.instantiation import build_connections  # noqa: E402
from scpg.model import paper_network  # noqa: E402
from scpg.neuromorphic.nir_io import read_nir, write_nir  # noqa: E402

NET = paper_network(n=8)


@pytest.fixture(scope="module")
def valid(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("nir") / "valid.nir"
    write_nir(path, NET, build_connections(NET, 3))
    return path


def mutated(valid: Path, tmp_path: Path, change) -> Path:
    path = tmp_path / "hostile.nir"
    shutil.copy(valid, path)
    with h5py.File(path, "r+") as f:
        change(f)
    return path


def refused(path: Path, *needles: str) -> str:
    with pytest.raises(ConfigError) as err:
        read_nir(path)
    text = str(err.value)
    assert "\n" not in text and all(n in text for n in needles), text
    return text


def test_a_valid_file_reads_back(valid):
    network, connections = read_nir(valid)
    assert network == NET and connections.n_synapses == build_connections(NET, 3).n_synapses


def test_a_node_type_it_does_not_map_is_refused_by_name(valid, tmp_path):
    def conv(f):
        node = f["node/nodes/A"]
        del node["type"]
        node["type"] = "Conv2d"

    refused(mutated(valid, tmp_path, conv), "NIR node 'A' is a Conv2d; allowed: Input")


def test_a_huge_declared_array_is_refused_before_it_is_read(valid, tmp_path):
    def huge(f):
        node = f["node/nodes/A"]
        del node["v_leak"]
        node.create_dataset("v_leak", shape=(10**9,), dtype="f8")     # declared, never written: a small file

    path = mutated(valid, tmp_path, huge)
    assert path.stat().st_size < 10**7
    refused(path, "declare", "allowed: at most")


def test_nan_parameters_are_refused(valid, tmp_path):
    def nan(f):
        f["node/nodes/A/v_threshold"][0] = np.nan

    refused(mutated(valid, tmp_path, nan), "NIR node 'A' has a non-finite v_threshold")


def test_a_linear_delay_cycle_is_refused_not_a_hang(valid, tmp_path):
    """A Linear -> Delay -> Linear circle: the reader used to follow it for ever. In a child process with a
    deadline, so that a hang fails the test instead of the suite."""
    def cycle(f):
        edges = [tuple(e) for e in f["node/edges"][()]]
        linear = next(a for a, b in edges if a.startswith(b"w"))
        delay = next(b for a, b in edges if a == linear)
        others = [e for e in edges if e[0] != delay]
        del f["node/edges"]
        f["node/edges"] = np.array(others + [(delay, linear)], dtype=object)

    path = mutated(valid, tmp_path, cycle)
    code = ("import sys\nfrom scpg.errors import ConfigError\nfrom scpg.neuromorphic.nir_io import read_nir\n"
            f"try:\n    read_nir({str(path)!r})\nexcept ConfigError as e:\n    print(e); sys.exit(3)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 3 and "circle" in done.stdout, done.stdout + done.stderr


def test_a_truncated_or_garbled_file_is_refused(valid, tmp_path):
    data = valid.read_bytes()
    for k, blob in enumerate((data[: len(data) // 2], b"\x89HDF\r\n" + bytes(range(256)) * 10, b"")):
        path = tmp_path / f"bad{k}.nir"
        path.write_bytes(blob)
        refused(path, "not an NIR file")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(st.data())
def test_any_mutation_is_a_graph_or_one_error(valid, tmp_path, data):
    """Remove a node or an edge, or overwrite an array with a drawn value: a network, or one ConfigError."""
    with h5py.File(valid, "r") as f:
        nodes = sorted(f["node/nodes"])
        arrays = []
        f["node/nodes"].visititems(lambda name, obj: arrays.append(name) if isinstance(obj, h5py.Dataset)
                                   and obj.dtype.kind == "f" else None)
        n_edges = len(f["node/edges"])
    action = data.draw(st.sampled_from(["drop_node", "drop_edge", "value"]))

    def change(f):
        if action == "drop_node":
            del f["node/nodes"][data.draw(st.sampled_from(nodes))]
        elif action == "drop_edge":
            edges = list(f["node/edges"][()])
            edges.pop(data.draw(st.integers(0, n_edges - 1)))
            del f["node/edges"]
            f["node/edges"] = np.array(edges, dtype=object)
        else:
            ds = f["node/nodes"][data.draw(st.sampled_from(arrays))]
            value = data.draw(st.sampled_from([np.nan, np.inf, -np.inf, -1.0, 0.0, 1e300]))
            ds[...] = value

    path = mutated(valid, tmp_path, change)
    try:
        network, connections = read_nir(path)
    except ConfigError as err:
        assert "\n" not in str(err)
    else:
        assert connections.network == network


def test_a_zero_membrane_resistance_is_refused_not_divided_by(valid, tmp_path):
    def zero_r(f):
        f["node/nodes/A/r"][...] = 0.0
        if "metadata" in f["node"]:
            del f["node/metadata"]             # another tool dropped scpg's metadata: the nodes alone are read

    path = mutated(valid, tmp_path, zero_r)
    with pytest.raises(ConfigError) as err:
        read_nir(path)
    assert "\n" not in str(err.value) and "ZeroDivision" not in str(err.value)


def test_a_graph_whose_metadata_another_tool_dropped_says_so(valid, tmp_path):
    def drop(f):
        del f["node/metadata"]

    refused(mutated(valid, tmp_path, drop), "no 'network' metadata", "another tool may have dropped")

"""``--json`` is a contract: standard output holds exactly one JSON document, whatever a simulator prints (from
Python or from its C code) while it imports, sets up and runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest


def test_what_a_library_writes_to_fd_1_goes_to_stderr(capfd):
    from scpg.outputs import stdout_to_stderr

    with stdout_to_stderr():
        os.write(1, b"from C\n")
        print("from Python")
    print("after")
    out, err = capfd.readouterr()
    assert out == "after\n" and "from C" in err and "from Python" in err


@pytest.mark.parametrize("backend, module", [("nest", "nest"), ("neuron", "neuron"), ("native", None), ("brian2", "brian2"),
                                             ("spinnaker-emulated", None), ("loihi-emulated", None)])
def test_run_json_stdout_is_one_document(backend, module, tmp_path):
    if module is not None:
        pytest.importorskip(module)
        if backend in ("nest", "neuron"):
            pytest.importorskip("pyNN")
    cmd = [sys.executable, "-m", "scpg", "run", "--backend", backend, "--duration-ms", "200", "--no-plot", "--json",
           "--out", str(tmp_path / "o")]
    done = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)              # the whole of stdout, and nothing else
    assert summary["backend"] == backend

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


def strict(text: str):
    """``json.loads`` as a strict reader parses: the tokens NaN and Infinity are not JSON."""
    def refuse(token):
        raise ValueError(f"{token} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_an_undefined_number_is_null_not_nan():
    import numpy as np

    from scpg.records import dumps

    value = {"a": float("nan"), "b": (np.float64("inf"), 1.5), "c": np.array([1.0, np.nan]), "d": {"e": -np.inf}}
    assert strict(dumps(value)) == {"a": None, "b": [None, 1.5], "c": [1.0, None], "d": {"e": None}}


def test_compare_with_an_undefined_correlation_writes_strict_json(tmp_path, capsys):
    """Two Ref rates on a backend whose sweep does not vary: Pearson's r is undefined, and it is null on stdout and in
    compare.json (it was the token NaN, which strict readers refuse)."""
    from scpg.cli import main

    out = tmp_path / "cmp"
    assert main(["compare", "--backends", "native,spinnaker-emulated", "--rates", "0,20", "--seeds", "1",
                 "--duration-ms", "400", "--transient-ms", "100", "--agreement-ms", "200", "--out", str(out),
                 "--json"]) == 0
    printed = strict(capsys.readouterr().out)
    written = strict((out / "compare.json").read_text())
    assert printed["sweep"]["pearson_r"]["spinnaker-emulated"] is None
    assert written["sweep"]["pearson_r"] == printed["sweep"]["pearson_r"]

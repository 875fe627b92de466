"""The ahead-of-time build of the run path (scpg.aot): the JIT's spikes, no numba loaded, never stale or misfed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scpg import jit

pytestmark = pytest.mark.skipif(not jit.HAVE_NUMBA, reason="numba not installed")


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    """The package's build where it is fresh (``make`` made it), else one made here (about 25 s)."""
    import sysconfig

    if jit.record(jit.PACKAGE_DIR) is not None:
        return jit.PACKAGE_DIR
    if shutil.which(os.environ.get("CC", "cc")) is None or not (Path(sysconfig.get_paths()["include"]) /
                                                                 "Python.h").exists():
        pytest.skip("no C compiler or no Python headers: runs use numba's JIT (scpg.aot says so at make)")
    from scpg.aot import build

    folder = tmp_path_factory.mktemp("aot")
    build(folder)
    return folder


#: A fresh process: 2 s of paper-steps on the native engine; prints the spikes' digest and what it loaded.
RUN = r"""
import hashlib, json, sys
from scpg.backends.registry import get_backend
from scpg.model.presets import preset
from scpg.sensors.schedule import paper_protocol
from scpg import jit
r = get_backend("native").run(preset("paper"), paper_protocol("paper-steps"), 2000.0, [3])[0]
h = hashlib.sha256(r.spikes.times_ms.tobytes() + r.spikes.senders.tobytes()).hexdigest()
print(json.dumps({"digest": h, "n": len(r.spikes.times_ms), "numba": "numba" in sys.modules,
                  "mujoco": "mujoco" in sys.modules,
                  "aot": jit.using_ahead_of_time("scpg.backends.native.kernels_jit", "advance_one")}))
"""

#: A fresh process: 0.5 s of a quadruped's walk; prints its state's digest and what it loaded.
WALK = r"""
import hashlib, json, sys
from scpg import jit
from scpg.robot.compose import ControllerConfig
from scpg.robot.simulation.env import make_robot_env
env = make_robot_env("quadruped", controller=ControllerConfig(seed=2))
env.reset(seed=2)
for _ in range(50):
    env.advance()
d = env.unwrapped.data
print(json.dumps({"digest": hashlib.sha256(d.qpos.tobytes() + d.qvel.tobytes()).hexdigest(),
                  "numba": "numba" in sys.modules,
                  "aot": jit.using_ahead_of_time("scpg.robot.simulation.physics_jit", "physics_steps")}))
"""


def _run(env: dict, script: str = RUN) -> dict:
    out = subprocess.run([sys.executable, "-c", script], env={**os.environ, **env}, check=True, capture_output=True,
                         text=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_build_gives_the_jit_spikes_and_loads_no_numba(build_dir):
    aot = _run({jit.DIR_VARIABLE: str(build_dir)})
    jitted = _run({"SCPG_AOT": "0"})
    assert aot["aot"] and not aot["numba"], aot          # the build was used, and numba never imported
    assert not aot["mujoco"]                             # nor MuJoCo: the robot's module is loaded apart
    assert not jitted["aot"] and jitted["numba"]
    assert aot["n"] > 1000 and aot["digest"] == jitted["digest"]   # the same spikes, bit for bit


def test_a_walk_runs_its_physics_ahead_of_time_and_loads_no_numba(build_dir):
    """The robot's module (scpg._aot_robot: the physics loop calling MuJoCo's mj_step) loads once MuJoCo's library
    is global, and walks as the JIT does, state for state."""
    aot = _run({jit.DIR_VARIABLE: str(build_dir)}, WALK)
    jitted = _run({"SCPG_AOT": "0"}, WALK)
    assert aot["aot"] and not aot["numba"], aot
    assert not jitted["aot"] and jitted["numba"]
    assert aot["digest"] == jitted["digest"]


def test_a_build_made_from_other_sources_is_not_used(build_dir, tmp_path, monkeypatch):
    """An edited kernel (its digest differs) falls back to the JIT rather than run the old code."""
    rec = json.loads((build_dir / f"{jit.MODULE}.json").read_text())
    for so in build_dir.glob(f"{jit.MODULE}.*.so"):
        shutil.copy(so, tmp_path / so.name)
    (tmp_path / f"{jit.MODULE}.json").write_text(json.dumps({**rec, "digest": "0" * 64}))
    assert jit.record(tmp_path) is None
    monkeypatch.setenv(jit.DIR_VARIABLE, str(tmp_path))
    jit.reset()
    assert not jit.using_ahead_of_time("scpg.pairs", "split_pairs_compiled")
    monkeypatch.setenv(jit.DIR_VARIABLE, str(build_dir))
    jit.reset()
    assert jit.using_ahead_of_time("scpg.pairs", "split_pairs_compiled")


def test_arguments_no_signature_matches_go_to_the_jit(build_dir, monkeypatch):
    """pycc's functions read whatever memory they are given: a strided view or another dtype must not reach
    them (a strided int64 array read as contiguous gave wrong pairs, an int32 one crashed)."""
    monkeypatch.setenv(jit.DIR_VARIABLE, str(build_dir))
    jit.reset()
    split = jit.compiled("scpg.pairs", "split_pairs_compiled")
    assert isinstance(split, jit.AheadOfTime)
    flat = np.arange(40, dtype=np.int64)
    for arg in (flat, flat[::3], flat.astype(np.int32), flat.reshape(4, 10)[:, 0]):
        pre, post = split(arg, 7)
        assert np.array_equal(pre, arg // 7) and np.array_equal(post, arg % 7)
    assert split._jit is not None      # the odd ones went to the JIT
    assert not jit._matches(split.builds[0][0], (flat, 7.5)) and not jit._matches(split.builds[0][0], (flat, True))


@pytest.fixture(autouse=True)
def _forget_resolved():
    """Each test resolves the compiled functions afresh, and leaves none resolved from its environment."""
    jit.reset()
    yield
    jit.reset()


#: A fresh process with one numba thread (as a study's worker): a batch of 5 seeds, then each seed alone.
BATCH = r"""
import hashlib, json, sys
from scpg.backends.registry import get_backend
from scpg.model.presets import preset
from scpg.sensors.schedule import paper_protocol
net, stim = preset("cpg-ab"), paper_protocol("paper-steps")
native = get_backend("native")
batch = native.run(net, stim, 1000.0, [4, 5, 6, 7, 8])
alone = [native.run(net, stim, 1000.0, [s])[0] for s in (4, 5, 6, 7, 8)]
digest = lambda r: hashlib.sha256(r.spikes.times_ms.tobytes() + r.spikes.senders.tobytes()).hexdigest()
print(json.dumps({"same": [digest(a) == digest(b) for a, b in zip(batch, alone)], "numba": "numba" in sys.modules}))
"""


def test_a_one_thread_batch_runs_ahead_of_time_with_each_seeds_own_spikes(build_dir):
    out = subprocess.run([sys.executable, "-c", BATCH], check=True, capture_output=True, text=True, timeout=300,
                         env={**os.environ, jit.DIR_VARIABLE: str(build_dir), "NUMBA_NUM_THREADS": "1"})
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["same"] == [True] * 5 and not got["numba"], got

"""The compiled functions a single run calls, built ahead of time so that a run loads no numba.

``python -m scpg.aot`` (run by ``make`` after installing) compiles :data:`EXPORTS` with
``numba.pycc`` into the extension module ``scpg._aot`` beside this file, for this machine's CPU,
with the signatures a short run of the built-in engine gives numba's JIT (so the two compile the
same typed code), and records in ``_aot.json`` a digest of the source files they are built from.
:func:`scpg.jit.compiled` hands one out only while that digest still matches the files: an edited
kernel falls back to the JIT until ``make`` builds again. Without a C compiler the build says so
and every run uses the JIT (the same spikes, 0.5-1 s more per process: numba's import, SciPy's
with it, and its cache loads).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from scpg.jit import MODULE, PACKAGE_DIR, ROBOT_MODULE, source_digest

#: ``(module, function)`` of every compiled function an ahead-of-time build holds.
EXPORTS = (
    ("scpg.pairs", "split_pairs_compiled"),
    ("scpg.lowering_jit", "sort_batch"),
    ("scpg.lowering_jit", "spike_events"),
    ("scpg.backends.native.kernels_jit", "fill_masks"),
    ("scpg.backends.native.kernels_jit", "advance_one"),
    ("scpg.backends.native.kernels_jit", "advance_stream"),
    ("scpg.analysis.bursts_jit", "burst_intervals"),
    ("scpg.robot.control.servo_jit", "pd_commands"),
    ("scpg.robot.control.servo_jit", "line_commands"),
    ("scpg.robot.control.servo_jit", "servo_commands"),
    ("scpg.robot.control.motor_jit", "motor_update"),
    ("scpg.robot.control.targets_jit", "leg_targets"),
)
#: Those of the robot's module (:data:`scpg.jit.ROBOT_MODULE`): they call MuJoCo's C library.
ROBOT_EXPORTS = (
    ("scpg.robot.simulation.physics_jit", "physics_steps"),
)


def _sources() -> list[str]:
    """The files the exported functions are compiled from: their modules and the scpg modules those import
    names from (constants are frozen into the build)."""
    import ast
    import importlib

    root = PACKAGE_DIR.parent
    modules = {m for m, _ in EXPORTS + ROBOT_EXPORTS}
    for m in list(modules):
        for node in ast.walk(ast.parse(Path(importlib.import_module(m).__file__).read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("scpg."):
                modules.add(node.module)
    modules.discard("scpg.jit")
    return sorted(str(Path(importlib.import_module(m).__file__).resolve().relative_to(root)) for m in modules)


def _collect_signatures() -> dict[str, list]:
    """Run the built-in engine briefly with the JIT and read the signatures numba compiled."""
    import importlib

    from scpg import jit
    from scpg.analysis.summary import population_bursts
    from scpg.backends.native.engine import NativeBackend
    from scpg.lowering import spike_events
    from scpg.model.presets import preset
    from scpg.sensors.schedule import constant

    before = os.environ.get("SCPG_AOT")
    os.environ["SCPG_AOT"] = "0"     # the JIT compiles what the run path calls; put back after
    jit.reset()
    try:
        (result,) = NativeBackend().run(preset("paper"), constant(2.5), 50.0, seeds=[1])   # a run: spike lists
        population_bursts(result.spikes)                                             # and its measures
        session = NativeBackend().open(preset("paper"), [1])                       # a closed loop: dense chunks
        for _ in range(3):
            spike_events(session.advance(100, 120.0)[0])
            session.stream(100, 120.0, session.slices["A"], session.slices["B"])   # a robot's chunk in one call
        robot_signatures()                                                    # a robot's servo and motor filter
    finally:
        if before is None:
            os.environ.pop("SCPG_AOT", None)
        else:
            os.environ["SCPG_AOT"] = before
        jit.reset()
    out = {}
    for module, name in EXPORTS + ROBOT_EXPORTS:
        dispatcher = getattr(importlib.import_module(module), name)
        out[f"{module}:{name}"] = list(dispatcher.signatures)
    return out


def robot_signatures() -> None:
    """Call the robot servo's kernels once with the argument types :class:`~scpg.robot.simulation.env.SCPGWrapper`
    passes (C-contiguous float64 joint arrays, int64 indices, Python floats), the motor filter's and the joint
    targets'."""
    from scpg.jit import compiled
    from scpg.robot.control.gait import GaitParameters, LegGeometry, MotorFilter
    from scpg.robot.simulation.headless import mujoco
    from scpg.robot.specs import robot_spec

    MotorFilter(GaitParameters(), 100, 100, 0.1).update(np.zeros(3, np.int64), np.ones(3, np.int64))
    spec = robot_spec("quadruped")                                # the legs' joint targets
    LegGeometry(spec.legs, spec.gait_parameters).targets(0.5, np.zeros(4), 0.65, np.ones(4), 1.0)
    m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body>'
                                       '</worldbody><actuator><motor joint="j"/></actuator></mujoco>')
    d = mujoco.MjData(m)                                           # the physics, as SCPGWrapper passes it
    one, j = np.zeros(1), np.zeros(1, np.int64)
    compiled("scpg.robot.simulation.physics_jit", "physics_steps")(
        m._address, d._address, 1, 1, one, d.ctrl, one, one, d.qpos, d.qvel, j, j, 0.0, 1.0, 0.0, 1.0, 10.0, j,
        np.ones(1), -np.ones(1), np.ones(1))

    x, i = np.zeros(2), np.arange(2, dtype=np.int64)
    compiled("scpg.robot.control.servo_jit", "pd_commands")(
        x, x, x, x, i, i, i, x, x, np.zeros(1), 0.5, 0.5, 0.5, np.zeros(2), np.zeros(2), 1, 0.01, 0.3, 0.1, 1.0,
        10.0, i, np.ones(2), -np.ones(2), np.ones(2), np.zeros(2))
    compiled("scpg.robot.control.servo_jit", "line_commands")(x, x, i, 1.0, 10.0, i, np.ones(2), -np.ones(2),
                                                               np.ones(2), np.zeros(2))
    compiled("scpg.robot.control.servo_jit", "servo_commands")(x, x, x, i, i, 0.005, 0.16, 0.03, 1.0, 10.0, i,
                                                                np.ones(2), -np.ones(2), np.ones(2), np.zeros(2))


def _describe(numba_type) -> list:
    from numba.core import types

    if isinstance(numba_type, types.Array):
        if numba_type.layout not in ("C", "A") or not numba_type.aligned:   # pragma: no cover
            raise TypeError(f"{numba_type}: only aligned C-contiguous or strided arrays are exported")
        return ["array", str(np.dtype(str(numba_type.dtype))), numba_type.ndim, numba_type.layout]
    if isinstance(numba_type, types.Integer):
        return ["int"]
    if isinstance(numba_type, types.Float):
        return ["float"]
    raise TypeError(f"{numba_type}: not an exportable argument")   # pragma: no cover


def build(folder: Path | str | None = None) -> dict:
    """Compile :data:`EXPORTS` into ``folder`` (default: the package) and write their record; returns it."""
    import importlib
    import shutil
    import tempfile
    import warnings

    import numba
    from numba.core.errors import NumbaPendingDeprecationWarning

    folder = Path(folder or PACKAGE_DIR)
    signatures = _collect_signatures()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC

        with tempfile.TemporaryDirectory(prefix=".aot-", dir=folder) as tmp:
            functions: dict[str, list] = {}
            for extension, exports in ((MODULE, EXPORTS), (ROBOT_MODULE, ROBOT_EXPORTS)):   # the robot's module:
                cc = CC(extension)                                                       # its functions call MuJoCo
                cc.output_dir, cc.target_cpu, cc.verbose = tmp, "host", False
                for module, name in exports:
                    py_func = getattr(importlib.import_module(module), name).py_func
                    for k, sig in enumerate(signatures[f"{module}:{name}"]):
                        symbol = f"{name}__{k}"
                        cc.export(symbol, sig)(py_func)
                        functions.setdefault(f"{module}:{name}", []).append(
                            {"symbol": symbol, "signature": [_describe(t) for t in sig], "extension": extension})
                cc.compile()
            (folder / f"{MODULE}.json").unlink(missing_ok=True)   # never a record beside a half-written module
            for name in (MODULE, ROBOT_MODULE):
                (built,) = Path(tmp).glob(f"{name}.*.so")
                for old in folder.glob(f"{name}.*.so"):
                    old.unlink()
                shutil.move(str(built), folder / built.name)
    sources = _sources()
    rec = {"python": sys.implementation.cache_tag, "numba": numba.__version__, "sources": sources,
           "digest": source_digest(sources), "functions": functions}
    from scpg.outputs import write_atomic

    write_atomic(folder / f"{MODULE}.json", json.dumps(rec, indent=1) + "\n")
    return rec


def main(argv: list[str] | None = None) -> int:
    """``python -m scpg.aot [FOLDER]``: build; without a C compiler, say so and leave the JIT in use."""
    args = sys.argv[1:] if argv is None else argv
    try:
        rec = build(args[0] if args else None)
    except Exception as err:   # a missing compiler shows up as several error types: each means "no build"
        print(f"scpg.aot: no ahead-of-time build ({type(err).__name__}: {err}); runs use numba's JIT",
              file=sys.stderr)
        return 0
    n = sum(len(v) for v in rec["functions"].values())
    print(f"scpg.aot: built {n} compiled functions ahead of time from {len(rec['sources'])} source files")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

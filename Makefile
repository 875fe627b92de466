# Two commands: `make run` (main job on the built-in engine) and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
AOT    := $(VENV)/.aot
# The compiled functions a single run calls, built ahead of time (scpg.aot): a run then loads no numba.
KERNEL_SOURCES := src/scpg/pairs.py src/scpg/lowering_jit.py src/scpg/backends/native/kernels_jit.py \
                  src/scpg/backends/native/kernels.py src/scpg/backends/native/compiled.py \
                  src/scpg/analysis/bursts_jit.py src/scpg/robot/control/servo_jit.py \
                  src/scpg/robot/control/motor_jit.py src/scpg/robot/control/targets_jit.py \
                  src/scpg/robot/control/targets_layout.py src/scpg/robot/simulation/physics_jit.py

.PHONY: run test docs bench reproduce calibrate robot-results clean

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

# Without a C compiler the build says so and runs use numba's JIT (same spikes, ~0.4 s more per run).
# compileall: bytecode for the package even where PYTHONDONTWRITEBYTECODE is set (0.1 s per run).
$(AOT): $(STAMP) $(KERNEL_SOURCES)
	$(PY) -m scpg.aot
	$(PY) -m compileall -q src
	touch $(AOT)

run: $(AOT)
	$(PY) -m scpg run --stimulus paper-steps --duration-ms 5000 --seed 1 --out out

# Three test processes (pytest-xdist; a file's tests stay in one): on 2 cores as fast as two when the machine is
# idle, 14 % faster beside a busy neighbour (docs/development.md); every test must hold on a loaded machine
# anyway. TEST_WORKERS=0 runs them in this process.
# PyNN's NEURON mechanisms are compiled first, once, so that no two processes compile them at once.
TEST_WORKERS ?= 3
test: $(AOT)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy
	$(PY) -c "from scpg.backends.pynn import import_simulator; import_simulator('neuron')" >/dev/null 2>&1 || true
	MPLBACKEND=Agg $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=20

# The API reference of every public module, from the docstrings (pdoc, offline) into out/api; fails on a
# reference to a scpg name that does not exist, in a docstring or a hand-written page.
docs: $(STAMP)
	$(PY) docs/api.py --out out/api

bench: $(AOT)
	$(PY) benchmarks/bench_cli.py --peers
	$(PY) benchmarks/bench_engine.py
	$(PY) benchmarks/bench_backends.py
	$(PY) benchmarks/bench_study.py
	$(PY) benchmarks/bench_robot.py
	$(PY) benchmarks/bench_calibrate.py
	$(PY) benchmarks/bench_write.py

reproduce: $(STAMP)
	$(PY) -m scpg reproduce all --out out/reproduce
	NUMBA_NUM_THREADS=1 $(PY) -m scpg.experiments.spinnaker_column --out out/reproduce/spinnaker-column

# The calibration (about 23 minutes on 2 cores), then the preset on the hardware's numerics, under mismatch
# and without each role on 200 unseen seeds (about 20 minutes); both resume from out/ after a kill.
calibrate: $(STAMP)
	$(PY) -m scpg calibrate --out src/scpg/model/calibration/paper.json --work out/calibration.work \
	  --report docs/results/calibration
	$(PY) -m scpg.experiments.robustness --preset paper --out docs/results/robustness/paper \
	  --work out/robustness.work --no-progress

# The closed-loop results in docs/results/robot (docs/robots.md); every study walks on a LocalCluster (both cores)
# and resumes from its folder after a kill; a folder made by other code (another paper preset, other gait measures)
# is refused, naming both: remove it to remake it. About 20 minutes on 2 cores when its robot-adapt lines ran inline.
ROBOT_OUT := docs/results/robot
ADAPT     := $(PY) -m scpg robot-adapt --seeds 5 --duration-s 20 --no-progress
SWEEP     := --open-voltages 0,1,2,3,4,5
robot-results: $(STAMP)
	$(PY) -m scpg.robot.studies.targets --seeds 31-60 --out $(ROBOT_OUT)/gait-targets
	$(PY) -m scpg.robot.studies.load_response --seeds 1-3 --out $(ROBOT_OUT)/load-response
	$(ADAPT) --model quadruped --condition payload --values 0,1,2,4 $(SWEEP) --out $(ROBOT_OUT)/adapt-quadruped-payload
	$(ADAPT) --model ant --condition payload --values 0,1,2,4 $(SWEEP) --out $(ROBOT_OUT)/adapt-ant-payload
	$(ADAPT) --model ant --condition payload --values 0,1,2,4 --sensor-gain -4.0539 --sensor-offset-v 6.9228 \
	  $(SWEEP) --out $(ROBOT_OUT)/adapt-ant-payload-inverting
	$(ADAPT) --model hexapod --condition payload --values 0,0.5,1,2 $(SWEEP) --out $(ROBOT_OUT)/adapt-hexapod-payload
	$(ADAPT) --model biped --condition payload --values 0,1,2,4 $(SWEEP) --out $(ROBOT_OUT)/adapt-biped-payload
	$(ADAPT) --model quadruped --condition slope --values 0,-10,10 --out $(ROBOT_OUT)/adapt-quadruped-slope
	$(ADAPT) --model quadruped --condition friction --values 1.0,0.5,0.25 --out $(ROBOT_OUT)/adapt-quadruped-friction
	$(ADAPT) --model quadruped --values 0,1,2,4 --sensor-feet LF --out $(ROBOT_OUT)/adapt-quadruped-payload-one-foot
	$(ADAPT) --model hexapod --values 0,0.5,1,2 --sensor-feet L1 --out $(ROBOT_OUT)/adapt-hexapod-payload-one-foot
	$(ADAPT) --model biped --values 0,1,2,4 --sensor-feet L --out $(ROBOT_OUT)/adapt-biped-payload-one-foot
	for m in quadruped hexapod biped; do \
	  $(ADAPT) --model $$m --condition roughness --values 0,0.005,0.01,0.02 --out $(ROBOT_OUT)/adapt-$$m-roughness; done
	$(PY) -m scpg.robot.studies.targets --offer --seeds 61-65 --models quadruped,hexapod,biped \
	  --out $(ROBOT_OUT)/gaits-offered
	for m in quadruped hexapod biped; do \
	  $(PY) -m scpg robot-feedback --model $$m --scheduler local --no-progress --out $(ROBOT_OUT)/feedback-$$m; done
	for m in quadruped hexapod biped; do \
	  $(PY) -m scpg robot-adaptation --model $$m --course mixed --tune-seeds 1,2 --seeds 11,12 --scheduler local \
	    --workers 2 --no-progress --out $(ROBOT_OUT)/adaptation-$$m; done
	for m in quadruped hexapod biped ant; do \
	  $(PY) -m scpg robot --model $$m --duration-s 10 --no-video --json --out $(ROBOT_OUT)/walk-$$m > /dev/null; \
	  $(PY) -m scpg robot --model $$m --duration-s 4 --gif --video-fps 12 --width 320 --height 240 \
	    --out $(ROBOT_OUT)/video-$$m; done

clean:
	rm -rf $(VENV) out

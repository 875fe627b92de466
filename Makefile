# Two commands: `make run` (main job on the built-in engine) and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run test bench reproduce calibrate clean

$(STAMP): pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

run: $(STAMP)
	$(PY) -m scpg run --stimulus paper-steps --duration-ms 5000 --seed 1 --out out

test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_engine.py
	$(PY) benchmarks/bench_backends.py
	$(PY) benchmarks/bench_study.py
	$(PY) benchmarks/bench_robot.py

reproduce: $(STAMP)
	$(PY) -m scpg reproduce all --out out/reproduce

calibrate: $(STAMP)
	$(PY) -m scpg calibrate --out src/scpg/model/calibration/paper.json

clean:
	rm -rf $(VENV) out

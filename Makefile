# The two commands a new user needs: `make demo` and `make test`. Both set up on first use.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := .setup-stamp
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: setup demo test test-slow bench clean

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh $(VENV)
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	test -d runs/demo_log/vehicle_pose || $(VENV)/bin/pacerplus synth --preset demo --seed 0 --out runs/demo_log
	$(VENV)/bin/pacerplus run runs/demo_log --out runs/demo --cores 2

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) benchmarks/bench_io.py
	$(PY) benchmarks/bench_body.py
	$(PY) benchmarks/bench_synth.py --preset demo
	$(PY) benchmarks/bench_terrain.py
	$(PY) benchmarks/bench_perception.py --generate runs/bench_synth
	$(PY) benchmarks/bench_physics.py --quick
	$(PY) benchmarks/bench_eval.py

clean:
	rm -rf runs .snakemake

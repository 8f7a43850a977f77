# flywheel_hybrid: every target sets up what it needs on a fresh machine.
# DDS discovery stays on loopback in everything started from here.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
VENV   ?= .venv
PY     := $(VENV)/bin/python
# The venv's interpreter: the distribution's CPython when there is one (Debian builds it with
# profile-guided optimisation; the batch benchmark runs about 20 % faster on it than on a
# CPython built without --enable-optimizations, see README "Performance"), else python3 on PATH.
# The ROS 2 wheels need CPython 3.10 .. 3.13.  Override with `make PYTHON=/path/to/python3`.
PYTHON ?= $(firstword $(wildcard /usr/bin/python3) python3)
# The batch core also runs on PyPy (Debian's pypy3, Python 3.9; numpy and PyYAML only, no ROS): an
# optional comparison only (`make pypy-venv`, then `make bench-pypy` or `make bench-cores`), as the
# compiled core (`make compiled`) is about 4 x faster than PyPy; `make test` does not install it.
PYPY      ?= pypy3
VENV_PYPY ?= .venv-pypy
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(PATH)
OUT    ?= out

.PHONY: all main test compiled clean-compiled compiler colcon-test lint bench bench-realtime-load bench-batch bench-cores bench-bus bench-strategies bench-sweep bench-chain bench-recording soak bench-pypy pypy-venv studies figures ablation clean print-python

all: main

# `pip install -e .` (PEP 660) installs no data_files, so setup.py's install_data puts them into the venv
# prefix: the ament index entry, share/flywheel_hybrid and lib/flywheel_hybrid/<node>, where
# `ros2 run flywheel_hybrid <node>` looks (AMENT_PREFIX_PATH=.venv).  They are copies: re-made when they change.
AMENT_DATA := $(wildcard resource/* resource/nodes/* config/*.yaml config/*.dbc config/*.xml launch/*.launch.py msg_defs/*)

$(VENV)/.installed: requirements.txt setup.py setup.cfg package.xml $(AMENT_DATA)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -U pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q -e .
	$(PY) -W "ignore:setup.py install is deprecated" setup.py -q install_data --install-dir $(abspath $(VENV))
	touch $@

venv: $(VENV)/.installed

$(VENV_PYPY)/.installed: requirements-pypy.txt
	command -v $(PYPY) >/dev/null || { apt-get update -q && apt-get install -y -q pypy3; }
	$(PYPY) -m venv $(VENV_PYPY)
	$(VENV_PYPY)/bin/python -m pip install -q -r requirements-pypy.txt
	touch $@

pypy-venv: $(VENV_PYPY)/.installed

## the compiled core: the model's modules compiled by mypyc from the same .py files, in place (every run in
## this tree then uses it; `make clean-compiled` goes back).  Needs a C compiler and the Python headers.
compiler:
	command -v gcc >/dev/null || { apt-get update -q && apt-get install -y -q gcc; }
	test -f "$$($(PYTHON) -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h" \
	    || { apt-get update -q && apt-get install -y -q python3-dev; }

compiled: $(VENV)/.installed compiler
	FLYWHEEL_HYBRID_COMPILE=1 $(PY) setup.py -q build_ext --inplace
	$(PY) -c "from flywheel_hybrid.model import compiled; print(compiled.status())"

clean-compiled:
	rm -f flywheel_hybrid/model/*.so
	rm -rf build

## main job: the distributed ECE-15 run of both drivelines, side by side with the batch model
main: $(VENV)/.installed
	mkdir -p $(OUT)
	$(VENV)/bin/flywheel-hybrid launch --cycle ece15 --driveline both --compare-batch \
	    --record $(OUT)/recordings --json $(OUT)/ece15_distributed.json
	$(VENV)/bin/flywheel-hybrid simulate --cycle ece15 --driveline both \
	    --json $(OUT)/ece15_batch.json --plot $(OUT)/ece15_fig6.png

## tests: model, contract, inputs, recording, bus, colcon layout, lint (pytest), then the launch tests of
## the real graph under colcon (colcon-test).  Each test runs once: `pytest test` alone runs them all too.
test: $(VENV)/.installed compiler
	$(PY) -m pytest -q -p no:cacheprovider -m "not launch" test
	$(MAKE) colcon-test

## colcon, as a ROS workspace would build the package and run its launch tests (the processes over DDS)
colcon-test: $(VENV)/.installed
	cd $(OUT) 2>/dev/null || mkdir -p $(OUT)
	colcon --log-base $(OUT)/colcon/log build --base-paths . --build-base $(OUT)/colcon/build \
	    --install-base $(OUT)/colcon/install
	colcon --log-base $(OUT)/colcon/log test --base-paths . --build-base $(OUT)/colcon/build \
	    --install-base $(OUT)/colcon/install --return-code-on-test-failure \
	    --pytest-args -q -p no:cacheprovider -m launch --event-handlers console_direct+
	colcon --log-base $(OUT)/colcon/log test-result --test-result-base $(OUT)/colcon/build --verbose

lint: $(VENV)/.installed
	$(VENV)/bin/flake8 --max-line-length 120 flywheel_hybrid test scripts launch

bench: bench-batch
	$(PY) scripts/bench.py graph --json $(OUT)/bench_graph.json

bench-realtime-load: $(VENV)/.installed
	$(PY) scripts/bench.py realtime-load --json $(OUT)/bench_realtime_load.json

bench-batch: $(VENV)/.installed
	$(PY) scripts/bench.py batch --json $(OUT)/bench_batch.json

## the interpreted, the compiled and (when there) the PyPy core side by side; then the sweep on the compiled core
bench-cores: $(VENV)/.installed compiler
	$(PY) scripts/bench.py cores --work-dir $(OUT)/bench_cores --json $(OUT)/bench_cores.json \
	    $$(command -v $(VENV_PYPY)/bin/python >/dev/null && echo --pypy $(abspath $(VENV_PYPY))/bin/python)
	PYTHONPATH=$(abspath $(OUT))/bench_cores/compiled $(PY) scripts/bench_sweep.py --variants 384 --json $(OUT)/bench_sweep_compiled.json

bench-strategies: $(VENV)/.installed
	$(PY) scripts/bench_strategies.py

bench-bus: $(VENV)/.installed
	$(PY) scripts/bench_bus.py --cycle ece15 --repeats 3 --domain-id 225 --json $(OUT)/bench_bus.json

bench-sweep: $(VENV)/.installed
	$(PY) scripts/bench_sweep.py --repeats 3 --json $(OUT)/bench_sweep.json

bench-chain: $(VENV)/.installed
	$(PY) scripts/bench_chain.py --json $(OUT)/bench_chain.json

bench-recording: $(VENV)/.installed
	$(PY) scripts/bench_recording.py

soak: $(VENV)/.installed
	$(PY) scripts/soak.py --runs 20 --loaded-runs 5 --make-test --json $(OUT)/soak.json

bench-pypy: $(VENV_PYPY)/.installed
	PYTHONPATH=$(CURDIR) $(VENV_PYPY)/bin/python scripts/bench.py batch \
	    --json $(OUT)/bench_batch_pypy.json

## design studies: every shipped cycle, the control-period convergence, the ablation and the optimum on ECE-15
studies: $(VENV)/.installed
	mkdir -p $(OUT)
	$(VENV)/bin/flywheel-hybrid cycles --optimum --markdown $(OUT)/cycles.md --json $(OUT)/cycles.json
	$(VENV)/bin/flywheel-hybrid period --cycle ece15 --markdown $(OUT)/period_ece15.md --json $(OUT)/period_ece15.json
	$(VENV)/bin/flywheel-hybrid ablation --cycle ece15 --markdown $(OUT)/ablation_ece15.md
	$(VENV)/bin/flywheel-hybrid optimum --cycle ece15 --json $(OUT)/optimum_ece15.json --plot docs/optimum_ece15.png

figures: $(VENV)/.installed
	$(VENV)/bin/flywheel-hybrid simulate --cycle ece15 --driveline both --plot docs/ece15_fig6.png \
	    --json $(OUT)/ece15_batch.json

ablation: $(VENV)/.installed
	$(VENV)/bin/flywheel-hybrid ablation --cycle ece15 --markdown $(OUT)/ablation_ece15.md

print-python:
	@echo $(PYTHON)

clean:
	rm -rf $(OUT) build install log

# Set-up is idempotent: each stamp is rebuilt only when its inputs change.
#   make run    set up, then run the paper's case study through the ROS graph
#   make test   set up, then run the test suite (what CI runs; 11-12 min on a fresh clone here)
#   make test-fast  the core and node unit tests, without multi-process DDS (under a minute)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
OUT    ?= results

DEPS_STAMP := $(VENV)/.stamp-deps
MSG_STAMP  := $(VENV)/.stamp-msg
PKG_STAMP  := $(VENV)/.stamp-pkg
BENCH_STAMP := $(VENV)/.stamp-bench
ANDES_STAMP := $(VENV)/.stamp-andes
WAKE_STAMP := $(VENV)/.stamp-wake
DASK_STAMP := $(VENV)/.stamp-dask
COMPILE_STAMP := $(VENV)/.stamp-compile

.PHONY: setup setup-test run test test-fast bench clean

# compileall skips what is compiled already, and the wheels' own test folders, which nothing
# imports; some wheels ship files that are not Python to compile (templates), which pip skips
# the same way
COMPILE := $(PY) -m compileall -q -j 2 -x '/tests?/' $(VENV)/lib > /dev/null 2>&1 || true

setup: $(PKG_STAMP)
	@$(COMPILE)

# the interfaces build beside the ANDES, FLORIS and Dask wheels and their byte-compiling, once
# the main wheels are in
setup-test:
	@$(MAKE) --no-print-directory --output-sync=target -j2 $(PKG_STAMP) $(COMPILE_STAMP)
	@$(MAKE) --no-print-directory setup

$(COMPILE_STAMP): $(DASK_STAMP)
	@$(COMPILE)
	touch $@

$(PY):
	$(PYTHON) -m venv $(VENV)

# Wheels go in without byte-compiling (pip compiles on one core); `setup` compiles them after,
# on two processes.
$(DEPS_STAMP): requirements.txt constraints.txt | $(PY)
	$(PY) -m pip install -q --no-compile -r requirements.txt -c constraints.txt
	touch $@

# msg_schemas: plain cmake against the ROS wheels, installed into the venv.
$(MSG_STAMP): $(DEPS_STAMP) msg_schemas/CMakeLists.txt msg_schemas/package.xml $(wildcard msg_schemas/msg/*.msg msg_schemas/srv/*.srv)
	rm -rf build/msg_schemas
	mkdir -p build && cmake -S msg_schemas -B build/msg_schemas -DBUILD_TESTING=OFF \
	  -DCMAKE_PREFIX_PATH=$(CURDIR)/$(VENV) -DCMAKE_INSTALL_PREFIX=$(CURDIR)/$(VENV) \
	  -DPython3_EXECUTABLE=$(CURDIR)/$(PY) > build/msg_schemas.log 2>&1 || (cat build/msg_schemas.log; exit 1)
	cmake --build build/msg_schemas -j2 >> build/msg_schemas.log 2>&1 || (tail -50 build/msg_schemas.log; exit 1)
	cmake --install build/msg_schemas >> build/msg_schemas.log 2>&1 || (tail -50 build/msg_schemas.log; exit 1)
	touch $@

# ANDES (grid_model: andes), optional for the core: the tests install it
$(ANDES_STAMP): requirements-andes.txt $(DEPS_STAMP)
	$(PY) -m pip install -q --no-compile -r requirements-andes.txt -c constraints.txt
	touch $@

# FLORIS, the wake model behind `wfc wake` (only it needs FLORIS; the tests check its winds)
$(WAKE_STAMP): requirements-wake.txt $(ANDES_STAMP)
	$(PY) -m pip install -q --no-compile -r requirements-wake.txt -c constraints.txt
	touch $@

# Dask distributed, behind `wfc campaign --scheduler` (only it needs Dask; the tests run a
# LocalCluster); after FLORIS, so that one pip at a time writes the venv
$(DASK_STAMP): requirements-dask.txt $(WAKE_STAMP)
	$(PY) -m pip install -q --no-compile -r requirements-dask.txt -c constraints.txt
	touch $@

$(PKG_STAMP): $(MSG_STAMP) setup.py setup.cfg package.xml
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	touch $@

run: setup
	$(VENV)/bin/wfc paper --out $(OUT)

# two workers for all but the real-time graphs, which then run alone (a loaded CPU stalls them);
# both parts always run, and the target fails if either did
test: setup-test
	@export WFC_MODEL_CACHE=$(CURDIR)/build/model_cache; $(PY) -m pytest -q -n 2 --dist loadfile -m "not realtime" --durations=15 test; a=$$?; \
	  $(PY) -m pytest -q -m realtime --durations=10 test; b=$$?; \
	  echo "make test: not realtime exit $$a, realtime exit $$b"; [ $$a -eq 0 ] && [ $$b -eq 0 ]

# two workers (pytest-xdist): these tests start no multi-process DDS graph, and each worker
# has its own ROS_DOMAIN_ID (test/conftest.py); a file's tests stay on one worker, so that its
# module fixtures are built once
test-fast: setup-test
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not graph and not slow and not realtime" test

# Benchmark-only dependencies (CasADi + IPOPT, the MPC peer), pinned in requirements-bench.txt.
$(BENCH_STAMP): requirements-bench.txt $(PKG_STAMP)
	$(PY) -m pip install -q -r requirements-bench.txt -c constraints.txt
	touch $@

bench: setup $(BENCH_STAMP)
	$(PY) bench/bench_sim.py
	$(PY) bench/bench_sdmd.py
	$(PY) bench/bench_mpc.py
	$(PY) bench/bench_recorder.py
	$(PY) bench/bench_e2e.py

clean:
	rm -rf build $(VENV)

# Two commands do all the set-up on a fresh machine:
#   make fly    simulated flight of the paper's scenario (ANFITSMC, lockstep), bag + report in runs/
#   make test   the test suite without the real-time flights (make test-realtime runs those)
PYTHON ?= python3
VENV ?= .venv
VPY := $(VENV)/bin/python
# The runtime set (requirements.txt) with the nodes' kernels compiled; the test set on top.
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
# pytest-xdist workers of make test (each test claims its own ROS domain, test/conftest.py).
# Two, one per core: three were faster on the quiet machine (7 min 29 s against 8 min 30 s)
# but slower with a core busy (CI 18 min 41 s against 16 min 49 s) and two tests failed there
# on the load (README).
# --dist loadfile: a test file's tests run on one worker, so a module fixture (a campaign, a
# flight several tests compare with) is built once, not once per worker.
TEST_WORKERS ?= 2

.PHONY: venv fly compare test test-realtime bench clean

# The core needs numpy, numba and PyYAML only (pinned in requirements.txt with the rest): they
# go in first, and the kernels `make fly` flies (the ANFITSMC update, the plant) compile into
# the venv's numba cache (core.jit) while pip installs the rest, so the first flight or
# `ros2 run` loads them instead of compiling. The other laws compile on first use, announced
# (`python -m anfitsmc_ros.core.warm controller plant` compiles them all ahead). A failed
# compile fails the step, after pip, with its status; the compile's lines come as they go.
# The core's set goes in without byte-compiling (--no-compile): pip would compile all of
# numpy and numba (5 s of CPU) before the kernels can start, where the compiling processes
# compile only the modules they import. The rest is byte-compiled by pip meanwhile, so the
# flight's processes do not each compile what they import (that cost the flight 13 s).
CORE_PINS := grep -iE '^(numpy|numba|pyyaml)[<>=!~ ]' requirements.txt
PIP := $(VPY) -m pip install --quiet
$(STAMP): requirements.txt setup.py
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(PIP) --no-compile $$($(CORE_PINS))
	$(VPY) -m anfitsmc_ros.core.warm controller plant --laws anfitsmc & compiling=$$!; \
	$(PIP) --upgrade pip && $(PIP) -r requirements.txt && \
	$(PIP) --no-deps --no-build-isolation -e .; installed=$$?; \
	if [ $$installed -ne 0 ]; then echo "make: pip failed (status $$installed)" >&2; fi; \
	wait $$compiling; compiled=$$?; \
	if [ $$compiled -ne 0 ]; then \
	  echo "make: compiling the kernels failed (status $$compiled; its output is above)" >&2; \
	fi; \
	[ $$installed -eq 0 ] && [ $$compiled -eq 0 ]
	touch $(STAMP)

$(TEST_STAMP): $(STAMP) requirements-test.txt
	$(VPY) -m pip install --quiet -r requirements-test.txt
	touch $(TEST_STAMP)

venv: $(STAMP)

fly: $(STAMP)
	$(VPY) -m anfitsmc_ros.fly --output runs/paper

compare: $(STAMP)
	$(VPY) -m anfitsmc_ros.fly --controller all --output runs/compare

# Real-time MAVLink flights depend on the machine's load: out of the default suite.
# pytest's status 5 (no test collected) would pass for an empty run if unnamed: it fails, said.
test: $(TEST_STAMP)
	$(VPY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "not realtime" test; status=$$?; \
	if [ $$status -eq 5 ]; then echo 'make test: pytest collected no test' >&2; fi; \
	exit $$status

test-realtime: $(TEST_STAMP)
	$(VPY) -m pytest -q -m realtime test

bench: $(STAMP)
	$(VPY) benchmarks/bench_core.py

clean:
	rm -rf build install log runs .pytest_cache

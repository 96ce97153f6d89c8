# Two commands do all the set-up on a fresh machine:
#   make fly    simulated flight of the paper's scenario (ANFITSMC, lockstep), bag + report in runs/
#   make test   the test suite without the real-time flights (make test-realtime runs those)
PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv fly compare test test-realtime bench clean

$(STAMP): requirements.txt setup.py
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -r requirements.txt
	$(VPY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

venv: $(STAMP)

fly: $(STAMP)
	$(VPY) -m anfitsmc_ros.fly --output runs/paper

compare: $(STAMP)
	$(VPY) -m anfitsmc_ros.fly --controller all --output runs/compare

# Real-time MAVLink flights depend on the machine's load: out of the default suite.
test: $(STAMP)
	$(VPY) -m pytest -q -m "not realtime" test

test-realtime: $(STAMP)
	$(VPY) -m pytest -q -m realtime test

bench: $(STAMP)
	$(VPY) benchmarks/bench_core.py

clean:
	rm -rf build install log runs .pytest_cache

# insgps_ros — the README's two commands are `make demo` and `make test`.
# Everything is set up on first use into .venv (Python venv with the ROS 2 Jazzy wheels and the
# project's own interface package built into it); a second run only re-does what changed.

SHELL := bash
.SHELLFLAGS := -eo pipefail -c
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
DEPS_STAMP := $(VENV)/.deps-stamp
MSGS_STAMP := $(VENV)/.msgs-stamp
MSG_SOURCES := $(shell find msg_defs -type f) tools/build_msgs.py
# The machine's pip config names local wheel folders that may not exist; pip warns once per package.
PIP_QUIET := grep -v "is ignored: it is neither a file nor a directory" || true

.PHONY: setup demo test check bench clean

setup: $(MSGS_STAMP)

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip 2>&1 | $(PIP_QUIET)

$(DEPS_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q -e '.[dev,msgs]' 2>&1 | $(PIP_QUIET)
	$(PY) -c "import rclpy, numpy, scipy, serial, rosbags, pyubx2, pyrtcm, pynmeagps"
	touch $@

$(MSGS_STAMP): $(DEPS_STAMP) $(MSG_SOURCES)
	$(PY) tools/build_msgs.py
	touch $@

# The daemon on simulated hardware (README): the five nodes, simulated DAQ / receivers / PPS, a few
# minutes of van drive, a bag of everything, the error table at the end. DEMO_SECONDS=600 for longer.
DEMO_SECONDS ?= 180
DEMO_DIR := build/demo/$(shell date +%Y%m%d-%H%M%S)
demo: setup
	$(VENV)/bin/insgps run --simulate --duration $(DEMO_SECONDS) --record $(DEMO_DIR)/bag --run-dir $(DEMO_DIR)

check: setup
	$(VENV)/bin/ruff check insgps_ros tests tools benchmarks
	$(VENV)/bin/mypy insgps_ros

test: check
	$(VENV)/bin/pytest -q

bench: setup
	$(PY) benchmarks/run.py $(BENCH)

clean:
	rm -rf $(VENV) build .pytest_cache .mypy_cache .ruff_cache

# fes_sim developer entry points. `make setup` builds everything into .venv/
# and is quick when nothing changed: each step leaves a stamp in
# .venv/.stamps/ and runs again only when one of its inputs is newer.
# The shell logic lives in scripts/.

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DELETE_ON_ERROR:

PYTHON ?= python3.11
VENV := .venv
STAMPS := $(VENV)/.stamps
MSG_BUILD_DIR := build/fes_sim_msgs
# Paths and options for pytest; default: the whole suite under test/ (make test),
# test/unit (make test-quick).
PYTEST_ARGS ?=

# Everything under msg_defs/, directories included, so that adding or
# removing a message rebuilds the interface package.
MSG_SOURCES := $(shell find msg_defs)
# tf2_msgs (TFMessage only, for /tf): no wheel on PyPI, so built like fes_sim_msgs.
TF2_MSGS_DIR := third_party/tf2_msgs
TF2_MSG_SOURCES := $(shell find $(TF2_MSGS_DIR))
# fes_sim itself is an editable install: code edits need no reinstall. What
# does: its metadata and entry points, and the data files it lays out.
FES_SIM_INPUTS := setup.py setup.cfg package.xml resource/fes_sim config $(wildcard config/*) $(wildcard config/foxglove/*) \
	fes_sim-gymnasium.pth scripts/install_fes_sim.sh scripts/link_ament_layout.py

.PHONY: setup test test-quick demo bench clean

setup: $(STAMPS)/fes_sim_msgs $(STAMPS)/tf2_msgs $(STAMPS)/fes_sim

$(STAMPS)/deps: requirements.txt constraints.txt scripts/install_deps.sh scripts/fix_cmake_paths.sh
	@scripts/step.sh deps 'Python packages into .venv' \
		scripts/install_deps.sh $(PYTHON) $(VENV) requirements.txt constraints.txt
	@mkdir -p $(@D) && touch $@

$(STAMPS)/fes_sim_msgs: $(STAMPS)/deps $(MSG_SOURCES) scripts/build_msgs.sh
	@scripts/step.sh fes_sim_msgs 'fes_sim_msgs interfaces (rosidl, CMake)' \
		scripts/build_msgs.sh $(VENV) msg_defs $(MSG_BUILD_DIR)
	@touch $@

$(STAMPS)/tf2_msgs: $(STAMPS)/deps $(TF2_MSG_SOURCES) scripts/build_msgs.sh
	@scripts/step.sh tf2_msgs 'tf2_msgs/TFMessage (rosidl, CMake)' \
		scripts/build_msgs.sh $(VENV) $(TF2_MSGS_DIR) build/tf2_msgs
	@touch $@

$(STAMPS)/fes_sim: $(STAMPS)/deps $(FES_SIM_INPUTS)
	@scripts/step.sh fes_sim 'fes_sim itself (editable, ament layout)' \
		scripts/install_fes_sim.sh $(VENV)
	@touch $@

test: setup
	source scripts/env.sh && pytest $(or $(PYTEST_ARGS),test)

# The edit loop: the unit tests (lint included) without those marked slow.
test-quick: setup
	source scripts/env.sh && pytest -m 'not slow' $(or $(PYTEST_ARGS),test/unit)

demo: setup
	source scripts/env.sh && $(VENV)/bin/fes-sim demo --output out/

bench: setup
	scripts/run_benchmarks.sh

clean:
	rm -rf $(VENV) build out .pytest_cache

# One-command set-up: `make demo` and `make test` create .venv from requirements.lock, build the
# phyre_msgs interfaces into it and install this project; a second run with nothing changed does
# nothing (stamp files in .venv record what is installed). The simulator's compiled step loop and
# painter are built into build/native/ (once per version of their source).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
MSG_SOURCES := $(shell find msgs -type f)
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: setup demo test bench clean-build

setup: $(VENV)/.deps-stamp $(VENV)/.msgs-stamp $(VENV)/.project-stamp $(VENV)/.native-stamp

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.deps-stamp: requirements.lock | $(BIN)/python
	$(BIN)/pip install --disable-pip-version-check --no-deps -r requirements.lock
	touch $@

$(VENV)/.msgs-stamp: $(VENV)/.deps-stamp $(MSG_SOURCES)
	rm -rf build/msgs
	cmake -S msgs -B build/msgs -G Ninja -DCMAKE_PREFIX_PATH=$(abspath $(VENV)) \
	  -DCMAKE_INSTALL_PREFIX=$(abspath $(VENV)) -DPython3_EXECUTABLE=$(abspath $(BIN)/python) \
	  -DBUILD_TESTING=OFF > build-msgs.log 2>&1 || (cat build-msgs.log; exit 1)
	cmake --build build/msgs -j2 >> build-msgs.log 2>&1 || (cat build-msgs.log; exit 1)
	cmake --install build/msgs >> build-msgs.log 2>&1 || (cat build-msgs.log; exit 1)
	rm -f build-msgs.log
	touch $@

$(VENV)/.project-stamp: $(VENV)/.deps-stamp pyproject.toml
	$(BIN)/pip install --disable-pip-version-check --no-deps --no-build-isolation -q -e .
	touch $@

$(VENV)/.native-stamp: $(VENV)/.project-stamp phyre_bench/native.c phyre_bench/native.h \
		phyre_bench/native.py
	$(BIN)/python -m phyre_bench.native
	touch $@

# The main job: the node graph on 2 test tasks per template of ball_within_template fold 0, K = 100,
# next to RAND and OPTIMAL(K): first with the shipped Dec[Joint] 1f forward model and its Conv3D-Latent
# classifier (tau = 1 context frame, tau' = 10), then with the simulator ("oracle") and the touch
# classifier; then the baselines of fold 0.
DEMO_CHECKPOINT := checkpoints/dec_joint_within_f0.pt
demo: setup
	$(BIN)/phyre-ros launch --setup ball_within_template --fold 0 --tasks-per-template 2 --k 100 \
	  --fwd dec_joint:$(DEMO_CHECKPOINT) --classifier conv3d_latent:$(DEMO_CHECKPOINT) \
	  --tau 1 --tau-prime 10 --out runs/demo
	$(BIN)/phyre-ros launch --setup ball_within_template --fold 0 --tasks-per-template 2 --k 100 \
	  --out runs/demo_oracle
	$(BIN)/phyre-ros baselines --setups ball_within_template --folds 0

# Lint (ruff, configured in pyproject.toml), then every test; `pytest -m fast` runs the quick ones.
test: setup
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/python bench/sim_speed.py

clean-build:
	rm -rf build $(VENV)/.msgs-stamp $(VENV)/.native-stamp

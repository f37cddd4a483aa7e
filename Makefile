# gyrocompass_sim: set-up, tests, demo and benchmarks.
# Everything runs from a local virtual environment (.venv) holding the pinned
# ROS 2 Jazzy wheels, and a colcon workspace built into install/.

SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := help

# DDS discovery stays on loopback: nothing here may multicast onto the network.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

PYTHON ?= python3
VENV := $(CURDIR)/.venv
VENV_STAMP := $(VENV)/.installed
BUILD_STAMP := $(CURDIR)/install/.built
REQUIREMENTS := requirements/ros.txt requirements/python.txt requirements/constraints.txt
BUILD_INPUTS := $(wildcard msg_defs/msg/*.msg) msg_defs/CMakeLists.txt $(wildcard msg_defs/cmake/*.cmake) \
                msg_defs/package.xml package.xml setup.py setup.cfg $(wildcard config/*.yaml config/sweeps/*.yaml config/tracks/*) \
                $(wildcard launch/*)
# The real ROS 2 command line and launch system, for the tests in tests/tooling/: wheels built
# from the upstream jazzy branches, and the source of composition_interfaces (launch_ros imports
# it; it has no wheel). A user's own clone has no ../shared; then `make test` installs nothing
# and those tests skip.
ROS2_TOOLS ?= $(abspath $(CURDIR)/../shared/ros2-tools)
TOOLS_STAMP := $(VENV)/.ros2-tools-installed
COMPOSITION_STAMP := $(CURDIR)/install/.composition_interfaces-built
COMPOSITION_SRC := $(CURDIR)/build/ros2-tools-src/composition_interfaces

# Written by `make setup`; `source install/env.bash` gives a shell all of this.
ENV_SCRIPT := $(CURDIR)/install/env.bash
ROS_ENV := source $(ENV_SCRIPT)

.PHONY: help setup tools lint test demo bench soak clean

help:
	@echo "make demo    set up everything, then run the default scenario through the ROS graph"
	@echo "make test    set up everything (and the ROS 2 tools where ../shared/ros2-tools exists), then run lint and the test suite"
	@echo "make tools   install the ROS 2 command line and launch system from ../shared/ros2-tools, for the tests"
	@echo "make lint    ruff over the whole tree (ruff.toml), mypy over physics/ and sim/ (mypy.ini)"
	@echo "make setup   create .venv, install the pinned wheels and build with colcon into install/"
	@echo "make bench   run the benchmarks under bench/ (writes bench/results.json and BENCHMARKS.md)"
	@echo "make soak    the test cases marked soak (deselected by make test), then the 24-hour soak of bench/soak.py"
	@echo "make clean   remove build/, install/, log/ (keeps .venv)"
	@echo "then: source install/env.bash   for a shell with gyrocompass, gyrocompass_node, ... on PATH"

$(VENV_STAMP): $(REQUIREMENTS)
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -c requirements/constraints.txt -r requirements/ros.txt -r requirements/python.txt
	touch $@

$(BUILD_STAMP): $(VENV_STAMP) $(BUILD_INPUTS)
	mkdir -p $(CURDIR)/log
	source $(VENV)/bin/activate && export AMENT_PREFIX_PATH=$(VENV) CMAKE_PREFIX_PATH=$(VENV) \
	  && colcon --log-level error build --symlink-install --base-paths . msg_defs \
	     --event-handlers console_direct- console_stderr- --cmake-args -DBUILD_TESTING=OFF -Wno-dev \
	     > $(CURDIR)/log/colcon-build.txt 2>&1 || { cat $(CURDIR)/log/colcon-build.txt; exit 1; }
	printf '%s\n' \
	  '# gyrocompass_sim: the venv (the ROS 2 Jazzy underlay from PyPI) and this workspace.' \
	  'source $(VENV)/bin/activate' \
	  'export AMENT_PREFIX_PATH=$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}' \
	  'export CMAKE_PREFIX_PATH=$(VENV)$${CMAKE_PREFIX_PATH:+:$$CMAKE_PREFIX_PATH}' \
	  'export ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}' \
	  'source $(CURDIR)/install/setup.bash' \
	  'export PATH=$(CURDIR)/install/gyrocompass_sim/lib/gyrocompass_sim:$$PATH' > $(ENV_SCRIPT)
	touch $@

setup: $(BUILD_STAMP)

$(TOOLS_STAMP): $(wildcard $(ROS2_TOOLS)/wheels/*.whl) requirements/ros2-tools.txt requirements/constraints.txt $(VENV_STAMP)
	$(VENV)/bin/pip install --quiet --no-deps $(ROS2_TOOLS)/wheels/*.whl
	$(VENV)/bin/pip install --quiet -c requirements/constraints.txt -r requirements/ros2-tools.txt
	touch $@

# A copy of upstream's package whose CMakeLists.txt ends with the include-path fix of msg_defs/.
$(COMPOSITION_STAMP): $(BUILD_STAMP) $(TOOLS_STAMP) msg_defs/cmake/wheel_include_dirs.cmake \
                      $(wildcard $(ROS2_TOOLS)/src/composition_interfaces/* $(ROS2_TOOLS)/src/composition_interfaces/srv/*)
	rm -rf $(COMPOSITION_SRC) && mkdir -p $(dir $(COMPOSITION_SRC))
	cp -r $(ROS2_TOOLS)/src/composition_interfaces $(COMPOSITION_SRC)
	printf '\ninclude(%s)\n' '$(CURDIR)/msg_defs/cmake/wheel_include_dirs.cmake' >> $(COMPOSITION_SRC)/CMakeLists.txt
	source $(VENV)/bin/activate && export AMENT_PREFIX_PATH=$(VENV) CMAKE_PREFIX_PATH=$(VENV) \
	  && colcon --log-level error build --symlink-install --base-paths $(COMPOSITION_SRC) \
	     --event-handlers console_direct- console_stderr- --cmake-args -DBUILD_TESTING=OFF -Wno-dev \
	     > $(CURDIR)/log/colcon-build-tools.txt 2>&1 || { cat $(CURDIR)/log/colcon-build-tools.txt; exit 1; }
	touch $@

ifneq ($(wildcard $(ROS2_TOOLS)/wheels),)
tools: $(COMPOSITION_STAMP)
else
tools:
	@echo "make tools: no $(ROS2_TOOLS); the tests that need the ROS 2 command line will skip"
endif

lint: $(VENV_STAMP)
	$(VENV)/bin/ruff check --quiet .
	$(VENV)/bin/mypy

test: setup tools lint
	$(ROS_ENV) && python -m pytest -q tests -m "not soak"

demo: setup
	$(ROS_ENV) && python -m gyrocompass_sim.commands.demo

bench: setup
	$(ROS_ENV) && python -m bench

# The soak-marked test cases, the kill -9 bound of a recorder at 20 random moments (make test
# runs 2), then the 24-hour soak of bench/soak.py.
soak: setup
	$(ROS_ENV) && python -m pytest -q tests -m soak
	$(ROS_ENV) && RECORDER_KILL_SEEDS=$$(seq -s, 1 20) python -m pytest tests/faults/test_recorder_kill.py -q -k window
	$(ROS_ENV) && python -m bench.soak

clean:
	rm -rf build install log

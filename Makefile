# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
#
# make demo   set up, start the node on the default robot and show it working from a client
# make test   set up and run the whole test suite
# make bench  set up and run the benchmarks (tables in bench/results/)
SHELL := /bin/bash
ROBOT ?= panda
# Every ROS process started from here keeps DDS discovery on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh $(ROBOT)

test: setup
	@bash scripts/test.sh

bench: setup
	@bash scripts/bench.sh

clean:
	rm -rf build install log

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
#
# make demo   set up, start the node on the default robot and show it working from a client
# make demo-pick  set up, start the node on the Panda and plan a pick and place (pick_and_place.png)
# make test   set up and run the whole test suite
# make bench  set up and run the benchmarks (tables in bench/results/)
SHELL := /bin/bash
ROBOT ?= panda
# Every ROS process started from here keeps DDS discovery on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: setup demo demo-pick test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh $(ROBOT)

demo-pick: setup
	@bash scripts/demo.sh panda dq_planner_demo_pick --picture pick_and_place.png

test: setup
	@bash scripts/test.sh

bench: setup
	@bash scripts/bench.sh

clean:
	rm -rf build install log

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""What the trajectory contract costs: durations against TOPP-RA's, in the same run.

For plans from each robot's home pose to the tip poses of random configurations, at full
scaling: TOPP-RA's own timing (the baseline: its velocities at the points, the controller's
cubic Hermite between them) against dq_planner's timing, which slows that down until the
cubic meets the limits. Both are replayed densely as joint_trajectory_controller runs them;
the table gives the duration ratio and the largest acceleration and velocity of each
replay over the limits.
Usage: python bench/timing_benchmark.py [--goals N] [--seed S]
"""

from __future__ import annotations

import argparse

from common import Robot, ROBOTS, stats_ms, timed, write_table
from dq_planner import plan_to_pose, TimingConfig
from dq_planner.timing import time_parametrize, toppra_timing
from dq_planner.trajectory_contract import cubic_segments, segment_extremes
import numpy as np


ACCELERATION = 5.0  # [rad/s^2], every joint
FULL = TimingConfig(velocity_scaling=1.0, acceleration_scaling=1.0)


def excess(trajectory, chain, accelerations: np.ndarray) -> tuple[float, float, float]:
    """Return (largest |a| / a_max, |v| / v_max, mrad beyond the position limits) of the cubic."""
    low, high, speed, accel = segment_extremes(cubic_segments(
        trajectory.times, trajectory.positions, trajectory.velocities))
    outside = max(float((chain.lower - low).max()), float((high - chain.upper).max()), 0.0)
    return (float((accel / accelerations).max()), float((speed / chain.velocity_limits).max()),
            1e3 * outside)


def rows_of(robot: Robot, count: int, seed: int) -> list[list]:
    """Rows of the table for one robot."""
    chain = robot.chain()
    start = chain.center if robot.home is None else np.array(robot.home)
    rng = np.random.default_rng(seed)
    accelerations = np.full(chain.dof, ACCELERATION)
    ratios, seconds, baseline, ours = [], [], [], []
    for _ in range(count):
        plan = plan_to_pose(chain, start, chain.tip_pose(chain.random_configuration(rng)))
        if not plan.success:
            continue
        reference = toppra_timing(plan.path, chain.velocity_limits, accelerations, FULL)
        timed_plan, elapsed = timed(time_parametrize, plan.path, chain.velocity_limits,
                                    accelerations, FULL, (chain.lower, chain.upper))
        ratios.append(timed_plan.duration / reference.duration)
        seconds.append(elapsed)
        baseline.append(excess(reference, chain, accelerations))
        ours.append(excess(timed_plan, chain, accelerations))
    baseline, ours = np.array(baseline), np.array(ours)
    _, median_ms, p95_ms = stats_ms(seconds)
    return [[robot.name, len(ratios), float(np.median(ratios)), float(np.percentile(ratios, 95)),
             float(np.max(ratios)), float(baseline[:, 0].max()), float(ours[:, 0].max()),
             float(baseline[:, 1].max()), float(ours[:, 1].max()), float(baseline[:, 2].max()),
             float(ours[:, 2].max()), median_ms, p95_ms]]


def main() -> None:
    """Run the benchmark and write bench/results/timing.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=100)
    parser.add_argument('--seed', type=int, default=3)
    options = parser.parse_args()
    rows = [row for robot in ROBOTS for row in rows_of(robot, options.goals, options.seed)]
    write_table(
        'timing', 'Trajectory timing: the contract against TOPP-RA alone, same plans, same run',
        ['robot', 'plans', 'duration / TOPP-RA median', 'p95', 'max',
         'max a / a_max TOPP-RA', 'ours', 'max v / v_max TOPP-RA', 'ours',
         'beyond position limits TOPP-RA [mrad]', 'ours', 'timing median [ms]', 'p95 [ms]'],
        rows, f"""
Plans from each robot's home pose to the tip poses of {options.goals} random configurations
(seed {options.seed}), timed at full scaling with {ACCELERATION} rad/s^2 on every joint. The
a, v and position columns are exact extrema of the cubic Hermite joint_trajectory_controller
runs between the points (positions and velocities sent, no accelerations). TOPP-RA bounds
the acceleration of its own spline through the points, not of that cubic; dq_planner slows
the trajectory uniformly until the cubic is within the limits, and makes the velocities
monotone where a segment would leave the position limits.""")


if __name__ == '__main__':
    main()

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Point-to-point planning along the screw and Cartesian path following, with a baseline.

The baseline is the seed notes' loop as written: ScLERP from the current pose each step,
``B = J^T (J J^T + l^2 I)^-1 J2``, and joint limits by clipping. Goals are the tip poses of
random configurations within the limits; plans start at each robot's home pose.
Usage: python bench/plan_benchmark.py [--goals N] [--seed S]
"""

from __future__ import annotations

import argparse

from common import Robot, ROBOTS, stats_ms, timed, write_table
from dq_planner import DualQuaternion, plan_to_pose, PlannerConfig, RobotChain
from dq_planner.cartesian import plan_cartesian_path
from dq_planner.differential import gamma_step, j2, pose_error
from dq_planner.sclerp import sclerp, screw_deviation
from dq_planner.timing import time_parametrize
import numpy as np


ACCELERATION = 5.0  # [rad/s^2] for the trajectory durations


def spatial_jacobian(chain: RobotChain, q: np.ndarray) -> np.ndarray:
    """The notes' spatial Jacobian J_s (6 x dof): ``[v_s; omega_s]``, v_s = pdot + p x omega."""
    position, _, jacobian = chain.pose_and_jacobian(q)
    jacobian[:3] += np.cross(position, jacobian[3:].T).T
    return jacobian


def notes_loop(chain: RobotChain, q: np.ndarray, goal: DualQuaternion,
               config: PlannerConfig) -> tuple[bool, list[DualQuaternion], np.ndarray]:
    """The seed's steps 2-5 as written (with the reading notes' corrections).

    Returns (converged, the tip poses, the last configuration).
    """
    poses = []
    for _ in range(config.max_iterations):
        pose = chain.tip_pose(q)
        poses.append(pose)
        position_error, orientation_error = pose_error(pose, goal)
        if (position_error <= config.position_tolerance
                and orientation_error <= config.orientation_tolerance):
            return True, poses, q
        tau = min(1.0, config.max_linear_step / max(position_error, 1e-12),
                  config.max_angular_step / max(orientation_error, 1e-12))
        target = sclerp(pose, goal, tau)
        p, a = pose.position(), pose.real
        j_s = spatial_jacobian(chain, q)
        b = j_s.T @ np.linalg.solve(j_s @ j_s.T + config.damping * np.eye(6), j2(p, a))
        q = chain.clip(q + config.beta * b @ gamma_step(p, a, target))
    return False, poses, q


def _home(robot: Robot, chain: RobotChain) -> np.ndarray:
    return chain.center if robot.home is None else np.array(robot.home)


def plan_rows(robot: Robot, count: int, seed: int) -> list[list]:
    """Rows of the point-to-point table for one robot."""
    chain = robot.chain()
    rng = np.random.default_rng(seed)
    goals = [chain.tip_pose(chain.random_configuration(rng)) for _ in range(count)]
    start = _home(robot, chain)
    config = PlannerConfig()
    rows = []
    for name in ('dq_planner', 'notes loop as written'):
        times, deviations, rotations, durations, solved = [], [], [], [], 0
        for goal in goals:
            if name == 'dq_planner':
                result, seconds = timed(plan_to_pose, chain, start, goal, config)
                success, poses = result.success, result.poses
                if success:
                    timing, _ = timed(time_parametrize, result.path, chain.velocity_limits,
                                      np.full(chain.dof, ACCELERATION))
                    durations.append(timing.duration)
            else:
                (success, poses, _), seconds = timed(notes_loop, chain, start, goal, config)
            times.append(seconds)
            if success:
                solved += 1
                distance, angle = screw_deviation(poses, poses[0], goal)
                deviations.append(1e3 * distance.max())
                rotations.append(1e3 * angle.max())
        mean, median, p95 = stats_ms(times)
        rows.append([robot.name, name, f'{100 * solved / count:.1f} %', median, p95,
                     float(np.median(deviations)), float(np.percentile(deviations, 95)),
                     float(np.percentile(rotations, 95)),
                     float(np.median(durations)) if durations else '-'])
    base = float(rows[1][2].rstrip(' %'))
    rows[0].append(f'{float(rows[0][2].rstrip(" %")) / base:.2f}')
    rows[1].append('1.00')
    return rows


def cartesian_rows(robot: Robot, count: int, seed: int) -> list[list]:
    """Rows of the Cartesian table: straight lines and arcs from the home pose."""
    chain = robot.chain()
    rng = np.random.default_rng(seed)
    home = chain.forward_kinematics(_home(robot, chain))
    rows = []
    for shape in ('line 0.2 m', 'arc r=0.1 m, 180 deg'):
        fractions, deviations, rotations, times = [], [], [], []
        for _ in range(count):
            waypoints = _line(home, rng) if shape.startswith('line') else _arc(home, rng)
            result, seconds = timed(plan_cartesian_path, chain, _home(robot, chain), waypoints)
            fractions.append(result.fraction)
            deviations.append(1e3 * result.max_position_deviation)
            rotations.append(1e3 * result.max_orientation_deviation)
            times.append(seconds)
        fractions = np.array(fractions)
        _, median, p95 = stats_ms(times)
        rows.append([robot.name, shape, f'{100 * np.mean(fractions == 1.0):.0f} %',
                     float(fractions.mean()), float(np.max(deviations)),
                     float(np.max(rotations)), median, p95])
    return rows


def _line(home: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    direction = rng.normal(size=3)
    end = home.copy()
    end[:3, 3] += 0.2 * direction / np.linalg.norm(direction)
    return [end]


def _arc(home: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """Half a circle of radius 0.1 m about a vertical axis, tool orientation turning along."""
    angle0 = rng.uniform(0, 2 * np.pi)
    centre = home[:3, 3] - 0.1 * np.array([np.cos(angle0), np.sin(angle0), 0.0])
    waypoints = []
    for step in np.linspace(0, np.pi, 7)[1:]:
        turn = np.eye(4)
        c, s = np.cos(step), np.sin(step)
        turn[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        pose = turn @ home
        offset = home[:3, 3] - centre
        pose[:3, 3] = centre + turn[:3, :3] @ offset
        waypoints.append(pose)
    return waypoints


def main() -> None:
    """Write bench/results/planning.md and bench/results/cartesian.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=200)
    parser.add_argument('--paths', type=int, default=30)
    parser.add_argument('--seed', type=int, default=2026)
    options = parser.parse_args()
    rows = [row for robot in ROBOTS for row in plan_rows(robot, options.goals, options.seed)]
    write_table('planning', f'Point-to-point planning, {options.goals} goals per robot', [
        'robot', 'planner', 'success', 'median [ms]', 'p95 [ms]', 'deviation median [mm]',
        'deviation p95 [mm]', 'rotation dev. p95 [mrad]', 'trajectory median [s]',
        'success / notes loop'], rows, f"""
Goals: tip poses of random configurations within the limits (seed {options.seed}), from
the home pose (Panda: middle of the limits; UR: elbow bent). Deviation: largest distance of
the tip poses along a successful plan from the ideal screw from start to goal. Trajectory:
duration after dq_planner's timing at its default scaling (a tenth) of the URDF velocity
limits and {ACCELERATION:g} rad/s^2.""")
    shipped = ROBOTS[:2]
    rows = [row for robot in shipped for row in cartesian_rows(robot, options.paths, options.seed)]
    config = PlannerConfig()
    write_table('cartesian', f'Cartesian path following, {options.paths} paths per shape', [
        'robot', 'path', 'complete', 'mean fraction', 'max deviation [mm]',
        'max rotation dev. [mrad]', 'median [ms]', 'p95 [ms]'], rows, f"""
Lines: 0.2 m in a random direction from the home pose. Arcs: half a circle of 0.1 m radius
about a vertical axis through 6 waypoints, the tool turning with the arc. Deviation: from
the ideal screw path, at the path points and between them, over the achieved part, as the
planner reports it; it is bounded by planner.path_position_tolerance
({config.path_position_tolerance * 1e3:g} mm) and planner.path_orientation_tolerance
({config.path_orientation_tolerance * 1e3:g} mrad). bench/cartesian_benchmark.py compares
lines with IK every centimetre, judged apart from the project's model.""")


if __name__ == '__main__':
    main()

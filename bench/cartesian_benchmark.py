# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cartesian lines: dq_planner's tracked screw against IK every centimetre (MoveIt's way).

Lines of LENGTH in random directions from the tip pose at the start (the middle of the
limits; a home pose for the UR arms and the JACO2, whose middles are singular), orientation
held.
Same lines, same run:

- dq_planner: :func:`dq_planner.cartesian.plan_cartesian_path` with its defaults;
- IK every 1 cm, as MoveIt's compute_cartesian_path does: TRAC-IK (distance mode, 5 ms)
  on each pose 1 cm apart along the line, seeded with the previous solution, the path
  ending at the first pose without a solution; then MoveIt's relative jump test
  (factor 10, dq_planner's default, on the whole path).

Both judged alike, by yourdfpy's FK (not the project's model): each joint path is timed
by dq_planner's timing (which the node publishes) and replayed as joint_trajectory_
controller's cubic through positions and velocities, SAMPLES per segment; the deviation
of a line is the tip's largest distance from the line over that replay. Fraction: the
part of the line covered (by the last point's distance along it for the IK); complete:
the whole line.
Usage: python bench/cartesian_benchmark.py [--lines N] [--seed S]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from common import ERD, FkJudge, Robot, ROOT, write_table
from dq_planner import PlannerConfig, TimingConfig
from dq_planner.cartesian import plan_cartesian_path
from dq_planner.timing import time_parametrize
import numpy as np
from scipy.interpolate import CubicHermiteSpline
from trac_ik.trac_ik import TracIK


UR_HOME = (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)
ARMS = (
    Robot('panda', ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp'),
    Robot('ur5e', ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0', UR_HOME),
    Robot('ur10', ERD / 'ur_description/urdf/ur10_robot.urdf', 'base_link', 'tool0', UR_HOME),
    Robot('xarm7', ERD / 'xarm_description/urdf/xarm7.urdf', 'link_base', 'link7'),
    # the middle of its limits is the arm stretched upright (three zero singular values):
    # Kinova's home pose instead
    Robot('kinova jaco2', ERD / 'kinova_description/robots/kinova.urdf',
          'j2s6s200_link_base', 'j2s6s200_end_effector', (4.80, 2.92, 1.00, 4.20, 1.45, 1.32)),
    Robot('z1', ERD / 'z1_description/urdf/z1.urdf', 'link00', 'link06'),
)
LENGTH = 0.15  # [m]
STEP = 0.01  # [m] between the IK's poses
IK_TIMEOUT = 0.005  # [s]
IK_EPSILON = 1e-5
JUMP_FACTOR = 10.0
SAMPLES = 10  # replayed samples per trajectory segment
ACCELERATION = 5.0  # [rad/s^2] for the timing


def replayed_deviation(judge: FkJudge, chain, path: np.ndarray, start: np.ndarray,
                       end: np.ndarray) -> float:
    """Return the tip's largest distance [m] from the segment start-end, the path replayed."""
    if len(path) < 2:
        return 0.0
    timed = time_parametrize(path, chain.velocity_limits, np.full(chain.dof, ACCELERATION),
                             TimingConfig(), (chain.lower, chain.upper), stop_at_corners=True)
    spline = CubicHermiteSpline(timed.times, timed.positions, timed.velocities, axis=0)
    fractions = np.linspace(0.0, 1.0, SAMPLES, endpoint=False)
    times = np.append((timed.times[:-1, None] + fractions * np.diff(timed.times)[:, None])
                      .ravel(), timed.times[-1])
    line = end - start
    worst = 0.0
    for q in spline(times):
        p = judge.pose(q)[:3, 3]
        t = np.clip((p - start) @ line / (line @ line), 0.0, 1.0)
        worst = max(worst, float(np.linalg.norm(p - (start + t * line))))
    return worst


def moveit_relative_cut(path: np.ndarray, factor: float) -> np.ndarray:
    """Return the path before its first long step (MoveIt's checkRelativeJointSpaceJump)."""
    if len(path) < 2:
        return path
    distances = np.abs(np.diff(path, axis=0)).sum(axis=1)
    over = np.flatnonzero(distances > factor * distances.mean())
    return path if not len(over) else path[:int(over[0]) + 1]


def ik_every_centimetre(tracik: TracIK, q0: np.ndarray, start: np.ndarray,
                        direction: np.ndarray) -> np.ndarray:
    """Return the joint path of TRAC-IK solutions 1 cm apart along the line."""
    path = [q0]
    for k in range(1, int(round(LENGTH / STEP)) + 1):
        target = start.copy()
        target[:3, 3] += k * STEP * direction
        q = tracik.ik(target[:3, 3], target[:3, :3], path[-1])
        if q is None:
            break
        path.append(np.asarray(q, dtype=float))
    return moveit_relative_cut(np.array(path), JUMP_FACTOR)


def run_arm(robot: Robot, count: int, seed: int) -> list[list]:
    """Rows for one arm: both methods on the same lines."""
    chain = robot.chain()
    judge = FkJudge(robot, chain.joint_names)
    q0 = chain.center if robot.home is None else np.array(robot.home)
    start = chain.forward_kinematics(q0)
    with tempfile.NamedTemporaryFile('w', suffix='.urdf') as urdf:
        urdf.write(robot.urdf.read_text())
        urdf.flush()
        tracik = TracIK(robot.base, robot.tip, urdf.name, timeout=IK_TIMEOUT,
                        epsilon=IK_EPSILON, solver_type='Distance')
    finite = np.isfinite(chain.lower)  # pytracik reads <safety_controller> limits as 0
    tracik.joint_limits = (np.where(finite, chain.lower, -1e9), np.where(finite, chain.upper, 1e9))
    rng = np.random.default_rng(seed)
    results = {'dq_planner': [], 'IK every 1 cm (TRAC-IK)': []}
    for _ in range(count):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        end = start.copy()
        end[:3, 3] += LENGTH * direction
        began = time.perf_counter()
        ours = plan_cartesian_path(chain, q0, [end], PlannerConfig())
        results['dq_planner'].append((ours.fraction, ours.plan.path,
                                      time.perf_counter() - began))
        began = time.perf_counter()
        path = ik_every_centimetre(tracik, q0, start, direction)
        seconds = time.perf_counter() - began
        along = (judge.pose(path[-1])[:3, 3] - start[:3, 3]) @ direction
        results['IK every 1 cm (TRAC-IK)'].append((min(1.0, max(0.0, along / LENGTH)), path,
                                                   seconds))
        for runs in results.values():  # judged alike: the replayed path's deviation
            fraction, path, seconds = runs[-1]
            runs[-1] = (fraction, replayed_deviation(judge, chain, path, start[:3, 3],
                                                     end[:3, 3]), seconds)
    rows = []
    for name, runs in results.items():
        fractions, deviations, seconds = (np.array(column) for column in zip(*runs))
        rows.append([robot.name, name, float(fractions.mean()),
                     f'{100 * np.mean(fractions >= 1.0 - 1e-6):.0f} %',
                     1e3 * float(np.median(deviations)),
                     1e3 * float(np.percentile(deviations, 95)),
                     1e3 * float(np.median(seconds)), 1e3 * float(np.percentile(seconds, 95))])
    return rows


def main() -> None:
    """Run every arm; write bench/results/cartesian_lines.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--lines', type=int, default=30, help='lines per arm')
    parser.add_argument('--seed', type=int, default=15)
    args = parser.parse_args()
    rows = []
    for robot in ARMS:
        rows += run_arm(robot, args.lines, args.seed)
        print(f'{robot.name}: done', flush=True)
    config = PlannerConfig()
    write_table('cartesian_lines', 'Cartesian lines: tracked screw against IK every centimetre',
                ['arm', 'method', 'mean fraction', 'complete', 'deviation median [mm]',
                 'deviation p95 [mm]', 'time median [ms]', 'time p95 [ms]'], rows,
                f"""{args.lines} lines of {LENGTH:g} m per arm (seed {args.seed}) in random
directions from the start's tip pose, orientation held; both methods on the same lines in
this run. dq_planner: default settings (path tolerance
{config.path_position_tolerance * 1e3:g} mm / {config.path_orientation_tolerance * 1e3:g}
mrad, jump factor {config.jump_threshold:g}). IK every {STEP * 100:g} cm: TRAC-IK, distance
mode, {IK_TIMEOUT * 1e3:g} ms per pose, seeded with the previous solution, MoveIt's relative
jump test (factor {JUMP_FACTOR:g}). Deviation: the tip's largest distance from the line,
by yourdfpy's FK, along each joint path timed by dq_planner's timing and replayed as the
controller's cubic ({SAMPLES} samples per segment); median and p95 over the lines.
Targets: mean fraction at least the IK's, median deviation at most 0.5 mm or the IK's.""")


if __name__ == '__main__':
    main()

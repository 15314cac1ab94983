# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""One-shot IK against TRAC-IK and a Pinocchio damped-least-squares loop, same targets.

TRAC-IK's benchmark convention: targets are the tip poses of random configurations within
the limits, every solve starts from the middle of the limits, a 5 ms budget, tolerance
1e-5. A solution counts only if it is within the joint limits and yourdfpy's forward
kinematics (not the project's model) confirms it; a solution outside the limits is counted
as a violation and not as solved. Usage: python bench/ik_benchmark.py [--targets N] [--seed S]
"""

from __future__ import annotations

import argparse
from pathlib import Path
import tempfile
import time

from common import FkJudge, RESULTS, Robot, ROBOTS, stats_ms, timed, write_table
from dq_planner import RobotChain, solve_ik
import numpy as np
import pinocchio as pin
from trac_ik.trac_ik import TracIK


TIMEOUT = 0.005  # [s]
TOLERANCE = 1e-5  # [m] and [rad]
# TRAC-IK's epsilon bounds each twist component; allow its norm over three components.
PEER_TOLERANCE = np.sqrt(3) * TOLERANCE


def dls_baseline(chain: RobotChain, target: np.ndarray, seed: np.ndarray,
                 rng: np.random.Generator) -> np.ndarray | None:
    """Pinocchio's IK example (log6 error, damped least squares, clipping) with restarts."""
    model, data, frame = chain._model, chain._data, chain._tip
    goal = pin.SE3(target)
    deadline = time.perf_counter() + TIMEOUT
    q = seed.copy()
    while time.perf_counter() < deadline:
        for _ in range(100):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacement(model, data, frame)
            error = data.oMf[frame].actInv(goal)  # the goal seen from the tip, iMd
            err = pin.log6(error).vector
            if np.linalg.norm(err[:3]) < TOLERANCE and np.linalg.norm(err[3:]) < TOLERANCE:
                return q
            jacobian = -pin.Jlog6(error.inverse()) @ pin.getFrameJacobian(
                model, data, frame, pin.LOCAL)
            step = -jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-12 * np.eye(6), err)
            q = chain.clip(pin.integrate(model, q, 0.8 * step))
            if time.perf_counter() >= deadline:
                return None
        q = chain.random_configuration(rng)
    return None


def run_robot(robot: Robot, count: int, seed: int) -> list[list]:
    """Return the table rows of one robot."""
    chain = robot.chain()
    rng = np.random.default_rng(seed)
    targets = [chain.forward_kinematics(chain.random_configuration(rng)) for _ in range(count)]
    seed_q = chain.center
    with tempfile.NamedTemporaryFile('w', suffix='.urdf') as urdf:
        urdf.write(robot.urdf.read_text())
        urdf.flush()
        tracik = TracIK(robot.base, robot.tip, urdf.name, timeout=TIMEOUT, epsilon=TOLERANCE,
                        solver_type='Speed')
    # pytracik reads <safety_controller> soft limits as 0: give it the real limits.
    finite = np.isfinite(chain.lower)
    tracik.joint_limits = (np.where(finite, chain.lower, -1e9), np.where(finite, chain.upper, 1e9))
    baseline_rng = np.random.default_rng(seed + 1)
    solvers = {
        'dq_planner': lambda t: _ours(chain, t, seed_q),
        'TRAC-IK (speed)': lambda t: tracik.ik(t[:3, 3], t[:3, :3], seed_q),
        'Pinocchio DLS + restarts': lambda t: dls_baseline(chain, t, seed_q, baseline_rng),
    }
    tolerance = {'dq_planner': TOLERANCE, 'TRAC-IK (speed)': PEER_TOLERANCE,
                 'Pinocchio DLS + restarts': TOLERANCE}
    judge = FkJudge(robot, chain.joint_names)
    measured = {}
    for name, solve in solvers.items():
        times, solved, violations = [], 0, 0
        for target in targets:
            q, seconds = timed(solve, target)
            times.append(seconds)
            if q is None:
                continue
            q = np.asarray(q, dtype=float)
            if np.any(q < chain.lower - 1e-12) or np.any(q > chain.upper + 1e-12):
                violations += 1
                continue
            solved += int(max(judge.errors(q, target)) <= tolerance[name])
        measured[name] = (solved / count, *stats_ms(times), violations)
    reference = measured['TRAC-IK (speed)']
    return [[robot.name, f'{chain.dof}', name, f'{100 * m[0]:.1f} %', m[1], m[2], m[3], m[4],
             f'{m[0] / reference[0]:.3f}', f'{m[2] / reference[2]:.2f}']
            for name, m in measured.items()]


def plot_rows(rows: list[list], output: Path) -> None:
    """Write bar charts of success rate and median time per solver and robot."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    robots = list(dict.fromkeys(row[0] for row in rows))
    solvers = list(dict.fromkeys(row[2] for row in rows))
    figure, axes = plt.subplots(1, 2, figsize=(12, 4))
    width = 0.8 / len(solvers)
    for k, solver in enumerate(solvers):
        mine = [next(r for r in rows if r[0] == robot and r[2] == solver) for robot in robots]
        x = np.arange(len(robots)) + k * width
        axes[0].bar(x, [float(r[3].rstrip(' %')) for r in mine], width, label=solver)
        axes[1].bar(x, [r[5] for r in mine], width, label=solver)
    for axis, label in zip(axes, ('success within 5 ms [%]', 'median time per solve [ms]')):
        axis.set_xticks(np.arange(len(robots)) + 0.4 - width / 2, robots, fontsize=8)
        axis.set_ylabel(label)
        axis.grid(axis='y', alpha=0.3)
    axes[0].set_ylim(0, 100)
    axes[0].legend(fontsize=8, loc='lower left')
    figure.suptitle('One-shot IK, TRAC-IK benchmark convention (bench/results/ik.md)')
    figure.tight_layout()
    figure.savefig(output, dpi=100)
    plt.close(figure)


def _ours(chain: RobotChain, target: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
    result = solve_ik(chain, target, seed, timeout=TIMEOUT)
    return result.q if result.success else None


def main() -> None:
    """Run every robot and write bench/results/ik.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--targets', type=int, default=1000)
    parser.add_argument('--seed', type=int, default=2026)
    options = parser.parse_args()
    rows = []
    for robot in ROBOTS:
        rows += run_robot(robot, options.targets, options.seed)
    plot_rows(rows, RESULTS / 'ik.png')
    write_table('ik', f'One-shot IK, {options.targets} targets per robot', [
        'robot', 'joints', 'solver', 'success', 'mean [ms]', 'median [ms]', 'p95 [ms]',
        'limit violations', 'success / TRAC-IK', 'median / TRAC-IK'], rows, f"""
Targets: tip poses of random configurations within the limits (seed {options.seed}); every
solve starts at the middle of the limits; budget {TIMEOUT * 1e3:g} ms; tolerance
{TOLERANCE:g} m and rad, checked by forward kinematics (TRAC-IK's epsilon bounds each twist
component, so its solutions are accepted within {PEER_TOLERANCE:.2g}). Times include failed
solves. TRAC-IK runs two threads per solve on a 2-core machine: run this benchmark alone.""")


if __name__ == '__main__':
    main()

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""``dq_planner_plot``: a picture of a plan, without ROS.

Plans from a params file and a goal (or reads a plan saved with ``--save``) and writes a
PNG: joint positions and velocities over time against their limits, and the tip path in
3-D beside the ideal screw path from start to goal. :func:`draw_task` draws a pick and
place task: its stages' tip paths among the scene's boxes (``dq_planner_demo_pick``).

    dq_planner_plot --params-file config/panda.yaml --goal 0.45 0.2 0.35 1 0 0 0 -o plan.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

from dq_planner import quaternion as quat
from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.params_file import chain_from_params_file
from dq_planner.planner import plan_to_pose
from dq_planner.sclerp import screw_deviation, screw_path
from dq_planner.timing import time_parametrize
import matplotlib
import numpy as np


def make_plan(params_file: Path, goal: list[float], start: list[float] | None) -> dict:
    """Plan and time a motion; return it as a JSON-ready dict."""
    chain, accelerations = chain_from_params_file(params_file)
    q0 = chain.center if start is None else np.array(start)
    rotation = np.array(goal[3:7]) if len(goal) == 7 else chain.tip_pose(q0).real
    goal_pose = DualQuaternion.from_pose(np.array(goal[:3]), rotation / np.linalg.norm(rotation))
    result = plan_to_pose(chain, q0, goal_pose)
    timed = time_parametrize(result.path, chain.velocity_limits, accelerations)
    return {
        'joint_names': list(chain.joint_names), 'message': result.message,
        'success': result.success, 'lower': chain.lower.tolist(), 'upper': chain.upper.tolist(),
        'velocity_limits': chain.velocity_limits.tolist(), 'times': timed.times.tolist(),
        'positions': timed.positions.tolist(), 'velocities': timed.velocities.tolist(),
        'tip_poses': [np.concatenate(p.to_pose()).tolist() for p in result.poses],
        'goal': np.concatenate(goal_pose.to_pose()).tolist(), 'base_link': chain.base_link,
    }


def draw(plan: dict, output: Path) -> None:
    """Write the PNG of a plan dict."""
    matplotlib.use('Agg')  # files only: no display needed
    import matplotlib.pyplot as plt
    times, q, v = (np.array(plan[k]) for k in ('times', 'positions', 'velocities'))
    lower, upper, vmax = (np.array(plan[k]) for k in ('lower', 'upper', 'velocity_limits'))
    poses = [DualQuaternion.from_pose(np.array(p[:3]), np.array(p[3:])) for p in plan['tip_poses']]
    goal = DualQuaternion.from_pose(np.array(plan['goal'][:3]), np.array(plan['goal'][3:]))
    ideal = np.array([p.position() for p in screw_path(poses[0], goal, 200)])
    tip = np.array([p.position() for p in poses])
    distance, angle = screw_deviation(poses, poses[0], goal)
    figure = plt.figure(figsize=(15, 8.5))
    grid = figure.add_gridspec(2, 2, width_ratios=(1.35, 1))
    names = plan['joint_names']
    colors = plt.cm.tab10(np.arange(len(names)))
    for row, (values, low, high, unit) in enumerate(
            ((q, lower, upper, 'rad'), (v, -vmax, vmax, 'rad/s'))):
        axis = figure.add_subplot(grid[row, 0])
        for j, name in enumerate(names):
            axis.plot(times, values[:, j], color=colors[j], label=name)
            for bound in (low[j], high[j]):
                if np.isfinite(bound):
                    axis.axhline(bound, color=colors[j], linestyle=':', linewidth=0.8)
        axis.set_ylabel(f'{"position" if row == 0 else "velocity"} [{unit}]')
        axis.grid(alpha=0.3)
        if row == 0:
            axis.set_title('joints (dotted: their limits)')
            axis.legend(fontsize=7, ncol=2, loc='best')
        else:
            axis.set_xlabel('time from start [s]')
    axis = figure.add_subplot(grid[:, 1], projection='3d')
    axis.plot(*ideal.T, color='0.5', linestyle='--', label='ideal screw (ScLERP)')
    axis.plot(*tip.T, color='tab:blue', marker='.', markersize=3, label='planned tip path')
    axis.scatter(*tip[0], color='tab:green', s=40, label='start')
    axis.scatter(*goal.position(), color='tab:red', s=40, label='goal')
    for pose in poses[::max(1, len(poses) // 8)] + [goal]:
        rotation = quat.to_matrix(pose.real)
        axis.quiver(*pose.position(), *(0.04 * rotation[:, 2]), color='tab:purple', linewidth=0.8)
    points = np.vstack((tip, ideal))
    centre = 0.5 * (points.max(axis=0) + points.min(axis=0))
    half = 0.5 * max(float(np.ptp(points, axis=0).max()), 0.1) + 0.04
    for setter, middle in zip((axis.set_xlim, axis.set_ylim, axis.set_zlim), centre):
        setter(middle - half, middle + half)  # equal scales: the path's true shape
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_zlabel('z [m]')
    axis.set_title(f'tip in {plan["base_link"]}: largest deviation from the screw '
                   f'{1e3 * distance.max():.2f} mm, {1e3 * angle.max():.2f} mrad\n'
                   '(arrows: tool z axis)', fontsize=9)
    axis.legend(fontsize=8, loc='upper left')
    figure.suptitle(f'{"plan" if plan["success"] else "FAILED plan"}: {plan["message"]}',
                    fontsize=10)
    figure.tight_layout()
    figure.savefig(output, dpi=110)
    plt.close(figure)


def draw_task(stages: list[tuple[str, np.ndarray]], boxes: list[tuple[str, tuple, np.ndarray]],
              base_link: str, title: str, output: Path) -> None:
    """Write the PNG of a task: each stage's tip path [m] and boxes (label, size, centre).

    ``stages``: (name, N x 3 tip positions in ``base_link``) in order; a box labelled with
    a colour name's prefix ('part') is drawn solid, the others translucent.
    """
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    figure = plt.figure(figsize=(9, 8))
    axis = figure.add_subplot(projection='3d')
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    for label, size, centre in boxes:
        points = centre + corners * np.asarray(size)
        held = label.startswith('part')
        axis.add_collection3d(Poly3DCollection(
            [points[f] for f in faces], alpha=0.8 if held else 0.15, edgecolor='0.3',
            linewidth=0.5, facecolor='tab:orange' if held else '0.6'))
        corner = [0.0, 0.0] if held else [-size[0] / 2, -size[1] / 2]
        axis.text(*(centre + [*corner, size[2] / 2 + 0.015]), label, fontsize=8)
    colors = plt.cm.tab10(np.arange(len(stages)))
    for (name, tip), color in zip(stages, colors):
        axis.plot(*tip.T, color=color, marker='.', markersize=3, label=name)
    axis.scatter(*stages[0][1][0], color='k', s=30, label='start')
    everything = np.vstack([tip for _, tip in stages]
                           + [c + corners * np.asarray(s) for _, s, c in boxes])
    centre = 0.5 * (everything.max(axis=0) + everything.min(axis=0))
    half = 0.5 * float(np.ptp(everything, axis=0).max()) + 0.02
    for setter, middle in zip((axis.set_xlim, axis.set_ylim, axis.set_zlim), centre):
        setter(middle - half, middle + half)  # equal scales
    axis.set_xlabel('x [m]')
    axis.set_ylabel('y [m]')
    axis.set_zlabel('z [m]')
    axis.legend(fontsize=8, loc='upper left')
    axis.set_title(f'tip path in {base_link} by stage\n{title}', fontsize=9)
    figure.tight_layout()
    figure.savefig(output, dpi=110)
    plt.close(figure)


def main(args: list[str] | None = None) -> int:
    """Parse the command line, plan or load, draw; return 0, or 1 if the plan failed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--params-file', type=Path, help='node params file naming the robot')
    source.add_argument('--plan', type=Path, help='a plan saved with --save')
    parser.add_argument('--goal', type=float, nargs='+', metavar='V',
                        help='x y z [m] in the base frame, optionally qw qx qy qz (default: '
                        'the start orientation)')
    parser.add_argument('--start', type=float, nargs='+', metavar='Q',
                        help='start joint positions (default: the middle of the limits)')
    parser.add_argument('--save', type=Path, help='also write the plan as JSON')
    parser.add_argument('-o', '--output', type=Path, default=Path('plan.png'))
    options = parser.parse_args(args)
    if options.params_file is not None:
        if options.goal is None or len(options.goal) not in (3, 7):
            parser.error('--goal needs 3 numbers (x y z) or 7 (x y z qw qx qy qz)')
        plan = make_plan(options.params_file, options.goal, options.start)
    else:
        plan = json.loads(options.plan.read_text())
    if options.save is not None:
        options.save.write_text(json.dumps(plan))
    draw(plan, options.output)
    print(f'{options.output}: {plan["message"]}')
    return 0 if plan['success'] else 1


if __name__ == '__main__':
    sys.exit(main())

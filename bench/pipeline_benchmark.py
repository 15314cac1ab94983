# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Point-to-point through the planning pipeline, against the notes loop and IK + RRTConnect.

Goals are the tip poses of random configurations (clear of self-collision where the arm has
a collision model), so every goal is reachable. Plans start at the middle of the limits (a
home pose for the UR arms, whose middle is the stretched arm) and at random configurations.
Three planners, same goals, same run:

- dq_planner's pipeline (:func:`dq_planner.motion.plan_motion`): the screw, then a
  collision-free IK solution and a joint-space motion.
- the seed notes' loop as written (``bench/plan_benchmark.py``).
- IK + joint motion: dq_planner's IK closest to the start (50 ms), then a straight joint
  motion, or OMPL's RRTConnect and simplification when the straight one collides.

Every answer is judged by yourdfpy's forward kinematics (``common.FkJudge``), not by the
project's model: reached means within 1 mm and 10 mrad. The shipped robots are checked for
self-collision with their capsules; example-robot-data's arms have mesh geometry only
(about 350 us per mesh pair), so they are planned with kinematics alone.
Usage: python bench/pipeline_benchmark.py [--goals N] [--seed S]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from common import ERD, FkJudge, Robot, ROOT, stats_ms, write_table
from dq_planner import DualQuaternion, PlannerConfig
from dq_planner.config import CollisionConfig, IkConfig
from dq_planner.ik import solve_ik
from dq_planner.joint_space import joint_motion
from dq_planner.motion import Motion, plan_motion
from dq_planner.params_file import geometry_from_params_file
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene
from dq_planner.sclerp import screw_deviation
import numpy as np
from plan_benchmark import notes_loop


ARMS = (
    (Robot('panda', ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp'),
     ROOT / 'config/panda.yaml'),
    (Robot('ur5e', ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0',
           (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)), ROOT / 'config/ur5e.yaml'),
    (Robot('ur10', ERD / 'ur_description/urdf/ur10_robot.urdf', 'base_link', 'tool0',
           (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)), None),
    (Robot('ur3', ERD / 'ur_description/urdf/ur3_robot.urdf', 'base_link', 'tool0',
           (0.0, -1.2, 1.6, -1.9, -1.57, 0.0)), None),
    (Robot('xarm7', ERD / 'xarm_description/urdf/xarm7.urdf', 'link_base', 'link7'), None),
    (Robot('kinova jaco2', ERD / 'kinova_description/robots/kinova.urdf',
           'j2s6s200_link_base', 'j2s6s200_end_effector'), None),
    (Robot('z1', ERD / 'z1_description/urdf/z1.urdf', 'link00', 'link06'), None),
)
BUDGET = 1.0  # [s] per plan
REACHED = (1e-3, 1e-2)  # [m], [rad] by yourdfpy's FK


def lengths(chain, path: np.ndarray) -> tuple[float, float]:
    """Return (joint-space length [rad], tip path length [m]) of a joint path."""
    joints = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    tips = np.array([chain.forward_kinematics(q)[:3, 3] for q in path])
    return joints, float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum())


def run_arm(robot: Robot, params, count: int, seed: int) -> list[list]:
    """Rows for one arm: both start kinds, three planners."""
    chain = robot.chain()
    judge = FkJudge(robot, chain.joint_names)
    avoidance = None
    if params is not None:
        geometry = geometry_from_params_file(params, chain)
        avoidance = Avoidance(geometry.scene(PlanningScene()), CollisionConfig())
    rng = np.random.default_rng(seed)

    def clear_configuration():
        while True:
            q = chain.random_configuration(rng)
            if avoidance is None or avoidance.scene.clearance(q) > 0.01:
                return q

    goals = [chain.forward_kinematics(clear_configuration()) for _ in range(count)]
    home = chain.center if robot.home is None else np.array(robot.home)
    rows = []
    for start_kind in ('home', 'random'):
        starts = [home if start_kind == 'home' else clear_configuration() for _ in goals]
        results = {name: [] for name in ('dq_planner pipeline', 'notes loop',
                                         'IK + joint motion')}
        for start, goal in zip(starts, goals):
            results['dq_planner pipeline'].append(_pipeline(chain, start, goal, avoidance))
            results['notes loop'].append(_notes(chain, start, goal))
            results['IK + joint motion'].append(_ik_joint(chain, start, goal, avoidance))
        for name, runs in results.items():
            reached = [r for r in runs if r['path'] is not None
                       and judge.reaches(r['path'][-1], r['goal'], REACHED)]
            _, median, p95 = stats_ms([r['seconds'] for r in runs])
            by_screw = sum(r['motion'] in (Motion.SCREW, Motion.SCREW_DETOUR) for r in reached)
            screw = f'{100 * by_screw / count:.1f} %' if name.startswith('dq') else ''

            joint_lengths, tip_lengths, deviations = [], [], []
            for r in (r for r in reached if len(r['path']) > 1):
                joints, tips = lengths(chain, r['path'])
                joint_lengths.append(joints)
                tip_lengths.append(tips)
                poses = [chain.tip_pose(q) for q in r['path'][::max(1, len(r['path']) // 50)]]
                distance, _ = screw_deviation(poses + [chain.tip_pose(r['path'][-1])],
                                              chain.tip_pose(r['path'][0]),
                                              chain.tip_pose(r['path'][-1]), 2e-3)
                deviations.append(1e3 * distance.max())
            rows.append([robot.name, start_kind, name, f'{100 * len(reached) / count:.1f} %',
                         screw, median, p95, _median(joint_lengths), _median(tip_lengths),
                         _median(deviations)])
    return rows


def _median(values) -> float:
    return float(np.median(values)) if values else float('nan')


def _pipeline(chain, start, goal, avoidance) -> dict:
    started = time.perf_counter()
    deadline = started + BUDGET
    plan = plan_motion(chain, start, goal, PlannerConfig(),
                       lambda: time.perf_counter() > deadline, avoidance, deadline=deadline)
    seconds = time.perf_counter() - started
    path = plan.result.path if plan.result.success else None
    return {'path': path, 'seconds': seconds, 'motion': plan.motion, 'goal': goal}


def _notes(chain, start, goal) -> dict:
    started = time.perf_counter()
    _, _, q = notes_loop(chain, start.copy(), DualQuaternion.from_matrix(goal), PlannerConfig())
    return {'path': q[None, :], 'seconds': time.perf_counter() - started, 'motion': None,
            'goal': goal}


def _ik_joint(chain, start, goal, avoidance) -> dict:
    started = time.perf_counter()
    ik = solve_ik(chain, goal, start, config=IkConfig(mode='distance', timeout=0.05),
                  avoidance=avoidance)
    path = None
    if ik.success:
        path, _ = joint_motion(chain, start, ik.q, avoidance,
                               BUDGET - (time.perf_counter() - started))
    return {'path': path, 'seconds': time.perf_counter() - started, 'motion': None,
            'goal': goal}


def main() -> None:
    """Run every arm; write bench/results/pipeline.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=500, help='goals per arm and start kind')
    parser.add_argument('--seed', type=int, default=3)
    args = parser.parse_args()
    rows = []
    for robot, params in ARMS:
        rows += run_arm(robot, params, args.goals, args.seed)
        print(f'{robot.name}: done', flush=True)
    write_table('pipeline', 'Point to point: the planning pipeline, the notes loop, IK + joint '
                'motion',
                ['arm', 'start', 'planner', 'reached', 'by the screw', 'median [ms]', 'p95 [ms]',
                 'joint path [rad]', 'tip path [m]', 'deviation [mm]'], rows,
                f"""{args.goals} goals per arm and start (seed {args.seed}), the tip poses of
random configurations; reached: the final configuration within {REACHED[0] * 1e3:g} mm and
{REACHED[1] * 1e3:g} mrad of the goal by yourdfpy's FK; budget {BUDGET:g} s per plan. By the
screw: the share of all goals reached by a SCREW or SCREW_DETOUR motion (the screw alone, the
pipeline's first step). Lengths and the deviation (largest tip distance from the straight
screw between the path's ends) are medians over the reached goals. The notes loop is judged
by its last configuration (its path is not kept: no lengths). panda and ur5e:
self-collision checked with their shipped geometry (the Panda's meshes, the UR5e's
capsules) and SRDFs; the other arms: kinematics only.""")
    sys.stdout.flush()
    os._exit(0)  # skip OMPL's nanobind leak report at interpreter exit


if __name__ == '__main__':
    main()

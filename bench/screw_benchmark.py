# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Free-space screw plans of 7-joint arms: the compiled loop against IK + RRTConnect.

Goals are the tip poses of random configurations; every plan starts at the middle of the
limits. Same goals, same run:

- the screw loop (:func:`dq_planner.plan_to_pose`), its iteration compiled
  (:class:`dq_planner.step_kernel.ScrewStep`); timed on every goal, also those it does not
  reach (it then runs until it stalls);
- IK + RRTConnect + simplification: dq_planner's IK (speed mode, the node's 5 ms budget),
  then OMPL's RRTConnect to the solution and its simplification
  (bench/ompl_rrt.py), then the densified path.

Both in free space. Kinematics only: the validity checker of RRTConnect has no pair to
check. The shipped Panda is also run as the node runs it, with its self-collision model
(capsules and SRDF pairs) in both planners.
Usage: python bench/screw_benchmark.py [--goals N] [--seed S]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from common import ERD, FkJudge, Robot, ROOT, write_table
from dq_planner import plan_to_pose, PlannerConfig
from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig, IkConfig
from dq_planner.ik import solve_ik
from dq_planner.joint_space import densify
from dq_planner.params_file import geometry_from_params_file
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene
import numpy as np
from ompl_rrt import ompl_rrt_connect


ARMS = (
    (Robot('panda', ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp'), None),
    (Robot('panda, self-collision', ROOT / 'urdf/panda.urdf', 'panda_link0', 'panda_hand_tcp'),
     ROOT / 'config/panda.yaml'),
    (Robot('xarm7', ERD / 'xarm_description/urdf/xarm7.urdf', 'link_base', 'link7'), None),
    (Robot('baxter right arm', ERD / 'baxter_description/urdf/baxter.urdf', 'right_arm_mount',
           'right_hand_link'), None),
)
BUDGET = 1.0  # [s] for RRTConnect
REACHED = (1e-3, 1e-2)  # [m], [rad] by yourdfpy's FK
TARGET_MEDIAN, TARGET_P95 = 10.0, 50.0  # [ms], the targets for the screw plan


def _free_space(chain) -> Avoidance:
    """An Avoidance with nothing to collide: no self pairs, an empty scene."""
    # example-robot-data's meshes are found as its package (they load; no pair is checked)
    os.environ['ROS_PACKAGE_PATH'] = str(ERD.parents[1])
    geometry = RobotGeometry(chain, CollisionConfig(self_collision=False))
    return Avoidance(geometry.scene(PlanningScene()), CollisionConfig(self_collision=False))


def run_arm(robot: Robot, params, count: int, seed: int) -> list[list]:
    """Rows for one arm: the screw loop, IK + RRTConnect and their ratio."""
    chain = robot.chain()
    judge = FkJudge(robot, chain.joint_names)
    avoidance = None
    if params is not None:
        geometry = geometry_from_params_file(params, chain)
        avoidance = Avoidance(geometry.scene(PlanningScene()), CollisionConfig())
    rng = np.random.default_rng(seed)
    goals = []
    while len(goals) < count:
        q = chain.random_configuration(rng)
        if avoidance is None or avoidance.scene.clearance(q) > 0.01:
            goals.append(chain.forward_kinematics(q))
    start = chain.center
    config = PlannerConfig()
    plan_to_pose(chain, start, goals[0], config, avoidance=avoidance)  # warm caches
    screw_seconds, screw_reached = [], []
    for goal in goals:
        began = time.perf_counter()
        result = plan_to_pose(chain, start, goal, config, avoidance=avoidance)
        screw_seconds.append(time.perf_counter() - began)
        screw_reached.append(result.success and judge.reaches(result.path[-1], goal, REACHED))
    checker = avoidance if avoidance is not None else _free_space(chain)
    peer_seconds, peer_reached = [], []
    for goal in goals:
        began = time.perf_counter()
        ik = solve_ik(chain, goal, start, config=IkConfig(), avoidance=avoidance)
        path = None
        if ik.success:
            states = ompl_rrt_connect(chain, start, ik.q[None, :], checker, BUDGET)
            path = None if states is None else densify(states)
        peer_seconds.append(time.perf_counter() - began)
        peer_reached.append(path is not None and judge.reaches(path[-1], goal, REACHED))
    screw_ms, peer_ms = 1e3 * np.array(screw_seconds), 1e3 * np.array(peer_seconds)
    rows = []
    for name, ms, reached in (('screw loop (compiled)', screw_ms, screw_reached),
                              ('IK + RRTConnect + simplification', peer_ms, peer_reached)):
        hits = ms[np.array(reached, dtype=bool)]
        rows.append([robot.name, name, f'{100 * len(hits) / count:.1f} %',
                     float(np.median(ms)), float(np.percentile(ms, 95)),
                     float(np.median(hits)), float(np.percentile(hits, 95)),
                     f'{np.median(ms) / np.median(peer_ms):.2f}'])
    return rows


def main() -> None:
    """Run every arm; write bench/results/screw.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--goals', type=int, default=500, help='goals per arm')
    parser.add_argument('--seed', type=int, default=5)
    args = parser.parse_args()
    rows = []
    for robot, params in ARMS:
        rows += run_arm(robot, params, args.goals, args.seed)
        print(f'{robot.name}: done', flush=True)
    write_table('screw', 'Free-space screw plans of 7-joint arms: compiled loop, IK + RRTConnect',
                ['arm', 'planner', 'reached', 'median [ms]', 'p95 [ms]',
                 'reached: median [ms]', 'reached: p95 [ms]', 'median / IK + RRTConnect'],
                rows,
                f"""{args.goals} goals per arm (seed {args.seed}), the tip poses of random
configurations, from the middle of the limits; both planners on the same goals in this run,
timed over every goal (a screw plan that does not reach its goal runs until it stalls).
Reached: the final configuration within {REACHED[0] * 1e3:g} mm and {REACHED[1] * 1e3:g} mrad
of the goal by yourdfpy's FK. Targets for the screw plan: median {TARGET_MEDIAN:g} ms or
less, p95 {TARGET_P95:g} ms or less, and faster than IK + RRTConnect. IK: speed mode,
5 ms; RRTConnect: {BUDGET:g} s budget, then OMPL's simplification and densification to
0.1 rad steps. The goals the screw does not reach are reached by the pipeline's fallback
(bench/results/pipeline.md). 'panda, self-collision' runs both planners with the shipped
capsules and SRDF pairs, as the node does; the other rows have no collision model.""")
    sys.stdout.flush()
    os._exit(0)  # skip OMPL's nanobind leak report at interpreter exit


if __name__ == '__main__':
    main()

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cluttered scenes in the spirit of MotionBenchMaker: tables and shelves, grasp goals.

Seeded scenes of our own making for the shipped Panda (its fingers open, 4 cm each): a
table with boxes and cylinders on it, goals from above; a bookshelf with parts on its
boards, goals from the front. For every part two goals: the pre-grasp (the tool point
10 cm back along the approach) and the grasp (the open fingers around the part). A goal
counts when IK with a long budget (1 s) finds a collision-free solution for it. From the
Panda's ready pose, dq_planner's pipeline (the screw, then the joint-space fallback)
against IK + OMPL's RRTConnect + its simplification on the same collision model, each
timed as the node times (full scaling) and checked by the trajectory contract, in the
same run (bench/collision_benchmark.py's runners).
Usage: python bench/cluttered.py [--scenes N] [--seed S] [--budget SECONDS]
"""

from __future__ import annotations

import argparse
import os
import sys

from collision_benchmark import PARAMS, Robot, run_ompl, run_pipeline
from common import stats_ms, write_table
from dq_planner.config import CollisionConfig
from dq_planner.ik import solve_ik
from dq_planner.planner import Avoidance
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
import numpy as np


READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
OPEN = (('panda_finger_joint1', 0.04),)  # the fingers open: 8 cm between them
STANDOFF = 0.1  # pre-grasp distance back along the approach [m]


def part(name: str, rng: np.random.Generator, base: np.ndarray, yaw: float,
         ) -> tuple[SceneObject, float]:
    """Return a box or cylinder standing on ``base`` (centre of its bottom) and its height."""
    height = rng.uniform(0.06, 0.14)
    centre = base + [0.0, 0.0, height / 2]
    if rng.random() < 0.5:
        width = rng.uniform(0.03, 0.05)
        shape = Primitive('box', (width, width, height))
    else:
        shape = Primitive('cylinder', (height, rng.uniform(0.015, 0.025)))
    w, z = np.cos(yaw / 2), np.sin(yaw / 2)
    return SceneObject(name, Pose(tuple(centre), (w, 0.0, 0.0, z)), (shape,)), height


def tool(approach: np.ndarray, across: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Return the 4x4 tool pose: z along ``approach``, y (the fingers' axis) along ``across``."""
    z = approach / np.linalg.norm(approach)
    y = across - (across @ z) * z
    y /= np.linalg.norm(y)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack((np.cross(y, z), y, z))
    pose[:3, 3] = at
    return pose


def spaced(rng: np.random.Generator, low, high, count: int, gap: float) -> list[np.ndarray]:
    """Return ``count`` points uniform in the box [low, high], at least ``gap`` apart."""
    found = []
    while len(found) < count:
        p = rng.uniform(low, high)
        if all(np.linalg.norm(p[:2] - f[:2]) >= gap for f in found):
            found.append(p)
    return found


def table_scene(rng: np.random.Generator):
    """A table in front of the robot with four parts on it; goals from above."""
    top = rng.uniform(0.05, 0.25)
    objects = [SceneObject('table', Pose((0.62, 0.0, top - 0.02)),
                           (Primitive('box', (0.5, 1.0, 0.04)),))]
    goals = []
    for i, at in enumerate(spaced(rng, (0.42, -0.35, top), (0.75, 0.35, top), 4, 0.14)):
        yaw = rng.uniform(-np.pi, np.pi)
        obj, height = part(f'part{i}', rng, at, yaw)
        objects.append(obj)
        across = np.array([np.cos(yaw), np.sin(yaw), 0.0])  # fingers on two of its faces
        grasp = tool(np.array([0.0, 0.0, -1.0]), across, at + [0.0, 0.0, height - 0.02])
        goals += [('pre-grasp', grasp @ standoff()), ('grasp', grasp)]
    return objects, goals


def shelf_scene(rng: np.random.Generator):
    """A bookshelf in front of the robot, parts on its two lower boards; goals from the front."""
    front, depth, half_width = rng.uniform(0.5, 0.62), 0.3, 0.4
    boards = (rng.uniform(0.15, 0.3), 0.0)
    boards = (boards[0], boards[0] + rng.uniform(0.28, 0.34))
    x = front + depth / 2
    objects = [SceneObject(f'board{k}', Pose((x, 0.0, z - 0.01)),
                           (Primitive('box', (depth, 2 * half_width, 0.02)),))
               for k, z in enumerate(boards + (boards[1] + 0.32,))]
    objects += [SceneObject(f'side{k}', Pose((x, s * half_width, (boards[1] + 0.32) / 2)),
                            (Primitive('box', (depth, 0.02, boards[1] + 0.32)),))
                for k, s in enumerate((-1, 1))]
    objects.append(SceneObject('back', Pose((front + depth, 0.0, (boards[1] + 0.32) / 2)),
                               (Primitive('box', (0.02, 2 * half_width, boards[1] + 0.32)),)))
    goals = []
    for k, z in enumerate(boards):
        for i, at in enumerate(spaced(rng, (front + 0.08, -0.28, z), (front + 0.16, 0.28, z),
                                      2, 0.18)):
            obj, height = part(f'part{k}{i}', rng, at, 0.0)
            objects.append(obj)
            # High enough for the hand (4 cm around the tool point) to clear the board.
            grasp = tool(np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                         at + [0.0, 0.0, max(height / 2, 0.05)])
            goals += [('pre-grasp', grasp @ standoff()), ('grasp', grasp)]
    return objects, goals


def standoff() -> np.ndarray:
    """Return the tool's transform back along its approach by STANDOFF."""
    back = np.eye(4)
    back[2, 3] = -STANDOFF
    return back


SCENES = {'table': table_scene, 'shelf': shelf_scene}


def main() -> None:
    """Plan every feasible goal of every scene with both planners; write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=10, help='scenes per kind')
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--budget', type=float, default=2.0, help='planning budget [s]')
    args = parser.parse_args()
    robot = Robot('panda', PARAMS['panda'])
    collision = CollisionConfig()
    results = {}  # (scene kind, goal kind, planner) -> runs
    offered = {}
    for kind, make in SCENES.items():
        rng = np.random.default_rng(args.seed)
        made = 0
        while made < args.scenes:
            objects, goals = make(rng)
            queries = robot.geometry.scene(PlanningScene(tuple(objects), OPEN))
            avoidance = Avoidance(queries, collision)
            if queries.clearance(READY) < 0.02:
                continue  # a scene on the ready pose
            made += 1
            for goal_kind, goal in goals:
                offered[kind, goal_kind] = offered.get((kind, goal_kind), 0) + 1
                if not solve_ik(robot.chain, goal, READY, timeout=1.0,
                                avoidance=avoidance).success:
                    continue
                for planner, run in (('dq_planner pipeline', run_pipeline),
                                     ('IK + RRTConnect', run_ompl)):
                    results.setdefault((kind, goal_kind, planner), []).append(
                        run(robot, READY, goal, queries, args.budget))
    rows = []
    for (kind, goal_kind, planner), runs in results.items():
        ok = [r for r in runs if r[0]]
        _, median, p95 = stats_ms([r[1] for r in ok] or [np.nan])
        rows.append([kind, goal_kind, planner, f'{len(runs)} of {offered[kind, goal_kind]}',
                     f'{100 * len(ok) / len(runs):.0f} %', median, p95,
                     1e3 * min((r[2] for r in ok), default=np.nan),
                     float(np.median([r[3] for r in ok])) if ok else np.nan])
    for kind, goal_kind in offered:
        pairs = [(a, b) for a, b in zip(results.get((kind, goal_kind, 'dq_planner pipeline'), []),
                                        results.get((kind, goal_kind, 'IK + RRTConnect'), []))
                 if a[0] and b[0]]
        if pairs:
            time_ratio = np.median([a[1] for a, _ in pairs]) / np.median([b[1] for _, b in pairs])
            duration_ratio = np.median([a[3] / b[3] for a, b in pairs])
            rows.append([kind, goal_kind, 'dq_planner / RRTConnect, both solved',
                         f'{len(pairs)}', '', f'time {time_ratio:.2f}x', '', '',
                         f'duration {duration_ratio:.2f}x'])
    write_table(
        'cluttered', 'Cluttered scenes: tables and shelves, pre-grasp and grasp goals',
        ['scene', 'goal', 'planner', 'feasible goals', 'success', 'median [ms]', 'p95 [ms]',
         'min clearance [mm]', 'median duration [s]'], rows,
        f'{args.scenes} seeded scenes per kind (seed {args.seed}), the shipped Panda from its '
        f'ready pose with its fingers open (4 cm each), budget {args.budget:g} s per plan. '
        'Feasible: IK with a 1 s budget finds a collision-free solution (of the goals '
        'offered). Times include timing at full scaling and the contract check; clearance '
        "along the controller's cubic (the contract's samples), safety distance 5 mm. "
        '"Both solved": medians over the goals both planners reached (durations: the '
        'median of the per-goal ratios).')
    sys.stdout.flush()
    os._exit(0)  # OMPL's nanobind bindings report "leaked" objects at exit


if __name__ == '__main__':
    main()

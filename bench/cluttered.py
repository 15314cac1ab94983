# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Cluttered scenes in the spirit of MotionBenchMaker: tables and shelves, grasp goals.

Seeded scenes of our own making for the shipped Panda (its fingers open, 4 cm each): a
table with boxes and cylinders on it, goals from above; a bookshelf with parts on its
boards, goals from the front. For every part two goals: the pre-grasp (the tool point
10 cm back along the approach) and the grasp (the open fingers around the part). A goal
counts when IK with a long budget (1 s) finds a collision-free solution for it. From the
Panda's ready pose, in the same run:

- dq_planner through the node started from config/panda.yaml: the scene by
  apply_planning_scene, each goal by plan_to_pose (full scaling, the fingers open in the
  request's start state), timed by the client (DDS included); its trajectories judged by
  the tests' own model (test/scene_geometry.py: coal shapes from the URDF's meshes placed
  by yourdfpy's FK) along joint_trajectory_controller's cubic (test/controller_replay.py).
- dq_planner's pipeline in this process, and IK + OMPL's RRTConnect + its simplification
  on the same collision model, each timed as the node times (full scaling) and checked by
  the trajectory contract (bench/collision_benchmark.py's runners).
Usage: python bench/cluttered.py [--scenes N] [--seed S] [--budget SECONDS]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from collision_benchmark import PARAMS, Robot, run_ompl, run_pipeline
from common import ROOT, ServiceClient, start_node, stats_ms, write_table
from dq_planner.config import CollisionConfig
from dq_planner.ik import solve_ik
from dq_planner.planner import Avoidance
from dq_planner.ros import conversions as conv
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
NODE, PIPELINE, OMPL = 'dq_planner (node)', 'dq_planner pipeline (in-process)', 'IK + RRTConnect'
JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
SAFETY = CollisionConfig().safety_distance
PLANNING = CollisionConfig().planning_distance
SCREW = 0  # dq_planner_interfaces/Motion: the straight screw; else a detour or joint motion


class NodeClient(ServiceClient):
    """apply_planning_scene and plan_to_pose of a running node."""

    def __init__(self) -> None:
        """Create the clients; wait for the services."""
        from dq_planner_interfaces.srv import ApplyPlanningScene, PlanToPose
        super().__init__('cluttered_bench', {'apply_planning_scene': ApplyPlanningScene,
                                             'plan_to_pose': PlanToPose})

    def apply(self, objects: list[SceneObject]) -> None:
        """Make ``objects`` the node's planning scene."""
        from dq_planner.ros.scene_messages import messages_of_scene
        from dq_planner_interfaces.srv import ApplyPlanningScene
        applied = self.call('apply_planning_scene', ApplyPlanningScene.Request(
            collision_objects=messages_of_scene(PlanningScene(tuple(objects)), 'panda_link0'),
            replace=True))
        assert applied is not None and applied.success, applied

    def plan(self, goal: np.ndarray, budget: float):
        """Plan from the ready pose (fingers open) to ``goal``.

        Returns (trajectory or None, its motion kind (Motion's value), seconds).
        """
        from dq_planner_interfaces.srv import PlanToPose
        from geometry_msgs.msg import PoseStamped
        target = PoseStamped(pose=conv.matrix_to_pose(goal))
        target.header.frame_id = 'panda_link0'
        start = conv.joint_state(JOINTS, READY)
        for name, value in OPEN:
            start.name.append(name)
            start.position.append(value)
        request = PlanToPose.Request(goal=target, start_state=start, velocity_scaling=1.0,
                                     acceleration_scaling=1.0, timeout=budget, execute=False)
        started = time.perf_counter()
        answer = self.call('plan_to_pose', request)
        seconds = time.perf_counter() - started
        if answer is None or not answer.success:
            return None, None, seconds
        return answer.trajectory, answer.motion.val, seconds


class Judge:
    """The tests' own model: the arm's URDF shapes against the scene's, along the replay."""

    def __init__(self) -> None:
        """Load the tests' model (test/) of the shipped Panda, its fingers open."""
        sys.path.insert(0, str(ROOT / 'test'))
        from controller_replay import replay
        from scene_geometry import ArmGeometry, scene_obstacles
        self.replay, self.obstacles = replay, scene_obstacles
        self.arm = ArmGeometry(ROOT / 'urdf/panda.urdf', 'panda_link0', dict(OPEN))

    def __call__(self, objects: list[SceneObject], trajectory) -> float:
        """Return the least clearance [m] to the objects over the controller's replay."""
        obstacles = self.obstacles(PlanningScene(tuple(objects)))
        run = self.replay(trajectory, samples_per_segment=4)
        return min(self.arm.clearance(JOINTS, q, obstacles) for q in run.q)


def main() -> None:
    """Plan every feasible goal of every scene with each planner; write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=10, help='scenes per kind')
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--budget', type=float, default=2.0, help='planning budget [s]')
    args = parser.parse_args()
    robot = Robot('panda', PARAMS['panda'])
    collision = CollisionConfig()
    results = {}  # (scene kind, goal kind, planner) -> (success, s, clearance, duration)
    offered, trajectories = {}, []
    node, log = start_node()
    client, judge = NodeClient(), Judge()
    try:
        # Goal by goal, the three planners in turn: a machine whose speed drifts during the
        # run slows them alike.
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
                client.apply(objects)
                for goal_kind, goal in goals:
                    offered[kind, goal_kind] = offered.get((kind, goal_kind), 0) + 1
                    if not solve_ik(robot.chain, goal, READY, timeout=1.0,
                                    avoidance=avoidance).success:
                        continue
                    for planner, run in ((PIPELINE, run_pipeline), (OMPL, run_ompl)):
                        results.setdefault((kind, goal_kind, planner), []).append(
                            run(robot, READY, goal, queries, args.budget))
                    trajectory, motion, seconds = client.plan(goal, args.budget)
                    trajectories.append((kind, goal_kind, objects, trajectory, motion,
                                         seconds))
    finally:
        client.close()
        node.terminate()
        node.wait()
    motions = {}  # (scene kind, goal kind) -> the node's motion kind per goal
    for kind, goal_kind, objects, trajectory, motion, seconds in trajectories:
        results.setdefault((kind, goal_kind, NODE), []).append(
            (False, seconds, np.nan, np.nan) if trajectory is None else
            (True, seconds, judge(objects, trajectory),
             conv.duration_to_seconds(trajectory.points[-1].time_from_start)))
        motions.setdefault((kind, goal_kind), []).append(motion)
    rows = []
    for (kind, goal_kind, planner), runs in sorted(results.items(), key=_order):
        ok = [r for r in runs if r[0]]
        _, median, p95 = stats_ms([r[1] for r in ok] or [np.nan])
        rows.append([kind, goal_kind, planner, f'{len(runs)} of {offered[kind, goal_kind]}',
                     f'{100 * len(ok) / len(runs):.0f} %', median, p95,
                     1e3 * min((r[2] for r in ok), default=np.nan),
                     sum(r[2] < SAFETY for r in ok) if planner == NODE else '',
                     sum(r[2] < PLANNING for r in ok) if planner == NODE else '',
                     float(np.median([r[3] for r in ok])) if ok else np.nan])
    for kind, goal_kind in offered:
        for ours in (NODE, PIPELINE):
            both = [(a, b, m) for a, b, m in zip(results.get((kind, goal_kind, ours), []),
                                                 results.get((kind, goal_kind, OMPL), []),
                                                 motions.get((kind, goal_kind), []))
                    if a[0] and b[0]]
            if not both:
                continue
            time_ratio = (np.median([a[1] for a, _, _ in both])
                          / np.median([b[1] for _, b, _ in both]))
            duration = f'duration {np.median([a[3] / b[3] for a, b, _ in both]):.2f}x'
            if ours == NODE:  # the straight screw apart from the joint motions and detours
                for name, pick in (('screw', lambda m: m == SCREW),
                                   ('joint or detour', lambda m: m != SCREW)):
                    ratios = [a[3] / b[3] for a, b, m in both if pick(m)]
                    duration += (f'; {name} {np.median(ratios):.2f}x of {len(ratios)}'
                                 if ratios else f'; {name}: none')
            rows.append([kind, goal_kind, f'{ours} / RRTConnect, both solved', f'{len(both)}',
                         '', f'time {time_ratio:.2f}x', '', '', '', '', duration])
    write_table(
        'cluttered', 'Cluttered scenes: tables and shelves, pre-grasp and grasp goals',
        ['scene', 'goal', 'planner', 'feasible goals', 'success', 'median [ms]', 'p95 [ms]',
         'min clearance [mm]', f'closer than {SAFETY * 1e3:g} mm',
         f'closer than {PLANNING * 1e3:g} mm', 'median duration [s]'],
        rows,
        f'{args.scenes} seeded scenes per kind (seed {args.seed}), the shipped Panda from its '
        f'ready pose with its fingers open (4 cm each), budget {args.budget:g} s per plan. '
        'Feasible: IK with a 1 s budget finds a collision-free solution (of the goals '
        'offered). The node: from config/panda.yaml, timed by its client (DDS included), '
        "clearance by the tests' own model (URDF meshes, yourdfpy's FK) over the "
        "controller's replay (4 samples per segment of its cubic), and the trajectories "
        'closer than the safety distance (what every trajectory keeps; the contract checks '
        'it) and than the planning distance (0.5 mm more, what the planners keep at their '
        'checked points) by it. '
        "Durations of the node's straight screws and of its joint motions and detours "
        'apart. In-process: times include timing at full '
        "scaling and the contract check; clearance by the planners' collision model along "
        "the controller's cubic (the contract's samples). \"Both solved\": medians over the "
        'goals both reached (durations: the median of the per-goal ratios). '
        f'Node log: {log}')
    sys.stdout.flush()
    os._exit(0)  # OMPL's nanobind bindings report "leaked" objects at exit


def _order(item) -> tuple:
    """Sort rows by scene, goal and planner (node, in-process, RRTConnect)."""
    (kind, goal_kind, planner), _ = item
    return (list(SCENES).index(kind), goal_kind != 'pre-grasp',
            (NODE, PIPELINE, OMPL).index(planner))


if __name__ == '__main__':
    main()

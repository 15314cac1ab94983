# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Random pick and place tasks: the node's plan_pick_and_place against a chain made by hand.

Seeded tasks for the shipped Panda: a table in front of the arm (its top 0.1-0.3 m high), a
shelf board to its left (0.3-0.5 m), a box part (4 cm square, 6-10 cm tall) standing on the
table at a random place and yaw among two other boxes, grasped from above on two of its
faces (either pair), placed standing on the shelf at a random place and yaw beside a box
already there; approach and retreat 8 cm, lift 10 cm. A task counts as feasible when IK
with a long budget (1 s) finds a collision-free solution for each of the six stage ends,
in its stage's scene.

- dq_planner: through the node started from config/panda.yaml, one plan_pick_and_place
  call per task (2 s per stage), timed by the client (DDS included).
- By hand, in this process on the same collision model (what a user chains from MoveIt's
  parts): the free stages by IK closest to the start (50 ms) and a straight joint motion,
  or OMPL's RRTConnect and simplification where it collides; the straight stages by IK
  every centimetre seeded at the last solution (5 ms each), cut at MoveIt's relative jump
  test (10x the mean step); every stage timed as the node times and checked by the contract.

Both are judged by the tests' own collision model (test/scene_geometry.py: coal shapes from
the URDF placed by yourdfpy's FK, the fingers open or closed, its own copy of the held part)
along joint_trajectory_controller's cubic (test/controller_replay.py): a collision is a
replayed configuration where a pair the stage does not allow is closer than 0; and the
straight stages' tip (yourdfpy's FK) against the straight line between their ends.
Usage: python bench/pick_place.py [--tasks N] [--seed S]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import os
import sys
import time

import coal
from collision_benchmark import PARAMS, Robot, timed_and_checked
from common import ROOT, ServiceClient, start_node, stats_ms, write_table
from dq_planner.config import CollisionConfig, TimingConfig
from dq_planner.ik import solve_ik
from dq_planner.joint_space import densify, path_is_clear
from dq_planner.planner import Avoidance
from dq_planner.ros import conversions as conv
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
import numpy as np
from ompl_rrt import ompl_rrt_connect
import yourdfpy


HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])
FINGER, FINGERS = 'panda_finger_joint1', ('panda_leftfinger', 'panda_rightfinger')
OPEN, CLOSED = 0.04, 0.02  # each finger [m]: open, and closed on the 4 cm part
APPROACH, LIFT = 0.08, 0.1  # [m]
PART_WIDTH = 0.04
STRAIGHT = ('approach', 'lift', 'place', 'retreat')
COLLISION = CollisionConfig()
TIMING = TimingConfig()  # the node's default scaling (10 %)
STEP = 0.01  # IK every centimetre [m]
JUMP_FACTOR = 10.0


@dataclass
class Task:
    """One pick and place: boxes (size, 4x4 pose), the grasp in the part, the place."""

    table: tuple
    shelf: tuple
    part_size: tuple
    part_at: np.ndarray
    grasp: np.ndarray
    place: np.ndarray
    clutter: list  # (size, 4x4 pose) of the other boxes

    def tool_poses(self) -> dict[str, np.ndarray]:
        """The tool pose at the end of each stage (base frame)."""
        up = np.eye(4)
        up[2, 3] = LIFT
        back = np.eye(4)
        back[2, 3] = -APPROACH
        at_grasp, at_place = self.part_at @ self.grasp, self.place @ self.grasp
        return {'pre_grasp': at_grasp @ back, 'approach': at_grasp, 'lift': up @ at_grasp,
                'carry': up @ at_place, 'place': at_place, 'retreat': at_place @ back}


def yawed(position, yaw: float) -> np.ndarray:
    """A 4x4 pose at ``position``, turned by ``yaw`` about the base z axis."""
    pose = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[:3, 3] = position
    return pose


def random_task(rng: np.random.Generator) -> Task:
    """A table, a shelf board, a part on the table, its grasp and its place on the shelf."""
    top = rng.uniform(0.1, 0.3)
    table = ((0.4, 0.5, 0.04), yawed([rng.uniform(0.4, 0.6), rng.uniform(-0.35, -0.15),
                                      top - 0.02], 0.0))
    board = rng.uniform(0.3, 0.5)
    shelf = ((0.3, 0.4, 0.03), yawed([rng.uniform(0.35, 0.55), rng.uniform(0.25, 0.4),
                                      board - 0.015], 0.0))
    height = rng.uniform(0.06, 0.1)
    size = (PART_WIDTH, PART_WIDTH, height)
    centre = table[1][:3, 3] + [rng.uniform(-0.1, 0.1), rng.uniform(-0.12, 0.12), 0.02]
    part_at = yawed(centre + [0.0, 0.0, height / 2], rng.uniform(-np.pi / 2, np.pi / 2))
    grasp = yawed([0.0, 0.0, height / 2 - 0.02], rng.integers(2) * np.pi / 2)
    grasp[:3, :3] = grasp[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # from above
    spot = shelf[1][:3, 3] + [rng.uniform(-0.08, 0.08), rng.uniform(-0.1, 0.1), 0.015]
    place = yawed(spot + [0.0, 0.0, height / 2], rng.uniform(-np.pi / 2, np.pi / 2))
    clutter = []  # two boxes on the table, one on the shelf, clear of the part's spots
    for (extent, surface), keep_clear, count in ((table, part_at, 2), (shelf, place, 1)):
        for _ in range(count):
            while True:
                other = tuple(rng.uniform([0.03, 0.03, 0.05], [0.06, 0.06, 0.12]))
                at = surface[:3, 3] + [rng.uniform(-0.3, 0.3) * extent[0],
                                       rng.uniform(-0.3, 0.3) * extent[1],
                                       extent[2] / 2 + other[2] / 2]
                if np.linalg.norm(at[:2] - keep_clear[:2, 3]) > 0.12 and all(
                        np.linalg.norm(at[:2] - c[1][:2, 3]) > 0.08 for c in clutter):
                    break
            clutter.append((other, yawed(at, rng.uniform(-np.pi, np.pi))))
    return Task(table, shelf, size, part_at, grasp, place, clutter)


def _object(name: str, size, pose: np.ndarray, **fields) -> SceneObject:
    return SceneObject(name, Pose.from_matrix(pose), (Primitive('box', tuple(size)),), **fields)


def stage_scenes(task: Task) -> dict[str, PlanningScene]:
    """Each stage's scene as plan_pick_and_place builds it (fingers, held part, allowances)."""
    table, shelf = _object('table', *task.table), _object('shelf', *task.shelf)
    part = _object('part', task.part_size, task.part_at)
    held = _object('part', task.part_size, np.linalg.inv(task.grasp),
                   attach_link='panda_hand_tcp', touch_links=FINGERS)
    placed = _object('part', task.part_size, task.place)
    touching = tuple(tuple(sorted(('part', f))) for f in FINGERS)
    resting = (('part', 'table'), ('part', 'shelf'))
    opened, closed = ((FINGER, OPEN),), ((FINGER, CLOSED),)
    others = tuple(_object(f'box{k}', *box) for k, box in enumerate(task.clutter))
    world, carried = (table, shelf, part, *others), (table, shelf, held, *others)
    released = (table, shelf, placed, *others)
    return {'pre_grasp': PlanningScene(world, opened),
            'approach': PlanningScene(world, opened, touching),
            'lift': PlanningScene(carried, closed, resting),
            'carry': PlanningScene(carried, closed),
            'place': PlanningScene(carried, closed, resting),
            'retreat': PlanningScene(released, opened, touching)}


def feasible(robot: Robot, task: Task, scenes: dict) -> bool:
    """Whether IK (1 s) finds a collision-free solution for every stage end."""
    for stage, pose in task.tool_poses().items():
        avoidance = Avoidance(robot.geometry.scene(scenes[stage]), COLLISION)
        if not solve_ik(robot.chain, pose, HOME, timeout=1.0, avoidance=avoidance).success:
            return False
    return True


def by_hand(robot: Robot, task: Task, scenes: dict) -> list | None:
    """The task chained from IK, RRTConnect and IK every centimetre; None where it fails."""
    chain, q, stages = robot.chain, HOME, []
    for stage, target in task.tool_poses().items():
        queries = robot.geometry.scene(scenes[stage])
        avoidance = Avoidance(queries, COLLISION)
        if stage in STRAIGHT:
            start = chain.forward_kinematics(q)
            steps = max(1, int(np.ceil(np.linalg.norm(target[:3, 3] - start[:3, 3]) / STEP)))
            path = [q]
            for k in range(1, steps + 1):
                pose = target.copy()
                pose[:3, 3] = start[:3, 3] + k / steps * (target[:3, 3] - start[:3, 3])
                ik = solve_ik(chain, pose, path[-1], timeout=0.005, mode='distance',
                              avoidance=avoidance)
                if not ik.success:
                    return None
                path.append(ik.q)
            path = np.array(path)
            distances = np.abs(np.diff(path, axis=0)).sum(axis=1)
            if np.any(distances > JUMP_FACTOR * distances.mean()):
                return None
        else:
            ik = solve_ik(chain, target, q, timeout=0.05, mode='distance', avoidance=avoidance)
            if not ik.success:
                return None
            path = np.array([q, ik.q])
            if not path_is_clear(avoidance, densify(path), COLLISION.trajectory_clearance):
                states = ompl_rrt_connect(chain, q, ik.q, avoidance, 2.0)
                if states is None:
                    return None
                path = states
        timed = timed_and_checked(robot, densify(path), queries, TIMING)
        if timed is None:
            return None
        msg = conv.trajectory_message(chain.joint_names, timed)
        stages.append((stage, msg))
        q = np.array(msg.points[-1].positions)
    return stages


class Judge:
    """The tests' own model: collisions along the controller's replay, straight-line error."""

    def __init__(self) -> None:
        """Load the tests' model (test/) and the shipped Panda for yourdfpy's FK."""
        sys.path.insert(0, str(ROOT / 'test'))
        from controller_replay import replay
        from scene_geometry import ArmGeometry
        self.replay, self.arm = replay, ArmGeometry
        self.urdf = ROOT / 'urdf/panda.urdf'
        self.fk = yourdfpy.URDF.load(str(self.urdf), load_meshes=False,
                                     build_collision_scene_graph=False)
        self.joints = tuple(f'panda_joint{i}' for i in range(1, 8))

    def tip(self, q: np.ndarray) -> np.ndarray:
        """The tool point [m] in the base frame by yourdfpy."""
        self.fk.update_cfg(dict(zip(self.joints, q)))
        return np.array(self.fk.get_transform('panda_hand_tcp', 'panda_link0'))[:3, 3]

    def __call__(self, task: Task, stages: list) -> tuple[int, float, float]:
        """Return (collisions, least allowed-pair clearance [m], worst line error [m])."""
        table = (coal.Box(*task.table[0]), task.table[1])
        shelf = (coal.Box(*task.shelf[0]), task.shelf[1])
        part = (coal.Box(*task.part_size), task.part_at)
        placed = (coal.Box(*task.part_size), task.place)
        others = [(coal.Box(*size), pose) for size, pose in task.clutter]
        free = self.arm(self.urdf, 'panda_link0', {FINGER: OPEN})
        holding = self.arm(self.urdf, 'panda_link0', {FINGER: CLOSED})
        holding.attach('panda_hand_tcp', coal.Box(*task.part_size), np.linalg.inv(task.grasp))
        checks = {  # (model, obstacles, links left out) that must stay clear
            'pre_grasp': [(free, [table, shelf, part, *others], ())],
            'approach': [(free, [table, shelf, *others], ()), (free, [part], FINGERS)],
            'lift': [(holding, [shelf, *others], ()), (holding, [table], ('panda_hand_tcp',))],
            'carry': [(holding, [table, shelf, *others], ())],
            'place': [(holding, [table, *others], ()),
                      (holding, [shelf], ('panda_hand_tcp',))],
            'retreat': [(free, [table, shelf, *others], ()), (free, [placed], FINGERS)]}
        collisions, least, line = 0, np.inf, 0.0
        for stage, msg in stages:
            run = self.replay(msg, samples_per_segment=4)
            for q in run.q:
                gap = min(model.clearance(self.joints, q, obstacles, exclude)
                          for model, obstacles, exclude in checks[stage])
                collisions += gap < 0.0
                least = min(least, gap)
            if stage in STRAIGHT:
                a, b = self.tip(run.q[0]), self.tip(run.q[-1])
                axis = (b - a) / max(np.linalg.norm(b - a), 1e-12)
                for q in run.q[::4]:
                    off = self.tip(q) - a
                    line = max(line, float(np.linalg.norm(off - (off @ axis) * axis)))
        return collisions, least, line


class NodeClient(ServiceClient):
    """apply_planning_scene and plan_pick_and_place of a running node."""

    def __init__(self) -> None:
        """Create the clients; wait for the services."""
        from dq_planner_interfaces.srv import ApplyPlanningScene, PlanPickAndPlace
        super().__init__('pick_place_bench', {'apply_planning_scene': ApplyPlanningScene,
                                              'plan_pick_and_place': PlanPickAndPlace})

    def plan(self, task: Task, world: PlanningScene):
        """Put ``world`` (the task's scene) into the node and plan the task.

        Returns (stages or None, seconds).
        """
        from dq_planner.ros.scene_messages import messages_of_scene
        from dq_planner_interfaces.srv import ApplyPlanningScene, PlanPickAndPlace
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import JointState
        applied = self.call('apply_planning_scene', ApplyPlanningScene.Request(
            collision_objects=messages_of_scene(world, 'panda_link0'), replace=True))
        assert applied is not None and applied.success, applied
        place = PoseStamped(pose=conv.matrix_to_pose(task.place))
        place.header.frame_id = 'panda_link0'
        start = conv.joint_state(tuple(f'panda_joint{i}' for i in range(1, 8)), HOME)
        start.name.append(FINGER)
        start.position.append(OPEN)
        request = PlanPickAndPlace.Request(
            object_id='part', grasps=[conv.matrix_to_pose(task.grasp)], approach_distance=APPROACH,
            lift_distance=LIFT, place=place, start_state=start,
            open_gripper=JointState(name=[FINGER], position=[OPEN]),
            closed_gripper=JointState(name=[FINGER], position=[CLOSED]),
            supports=['table', 'shelf'], timeout=2.0)
        started = time.perf_counter()
        answer = self.call('plan_pick_and_place', request)
        seconds = time.perf_counter() - started
        if answer is None or not answer.success:
            return None, seconds
        return list(zip(answer.stage_names, answer.stage_trajectories)), seconds


def main() -> None:
    """Run the tasks both ways; write bench/results/pick_place.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--tasks', type=int, default=40)
    parser.add_argument('--seed', type=int, default=11)
    args = parser.parse_args()
    robot, judge = Robot('panda', PARAMS['panda']), Judge()
    rng = np.random.default_rng(args.seed)
    tasks = []
    while len(tasks) < args.tasks:
        task = random_task(rng)
        scenes = stage_scenes(task)
        tasks.append((task, scenes, feasible(robot, task, scenes)))
    node, log = start_node()
    client = NodeClient()
    results = {'dq_planner (node)': [], 'by hand (IK + RRTConnect + IK per cm)': []}
    try:
        for task, scenes, ok in tasks:
            if not ok:
                continue
            stages, seconds = client.plan(task, scenes['pre_grasp'])
            results['dq_planner (node)'].append((stages, seconds))
            started = time.perf_counter()
            stages = by_hand(robot, task, scenes)
            results['by hand (IK + RRTConnect + IK per cm)'].append(
                (stages, time.perf_counter() - started))
            print(f'task {len(results["dq_planner (node)"])}: node {seconds:.2f} s', flush=True)
    finally:
        client.close()
        node.terminate()
        node.wait()
    feasible_count = sum(ok for _, _, ok in tasks)
    rows = []
    for name, runs in results.items():
        judged = [judge(task, stages) for (task, _, ok), (stages, _) in
                  zip([t for t in tasks if t[2]], runs) if stages is not None]
        planned = [seconds for stages, seconds in runs if stages is not None]
        _, median, p95 = stats_ms(planned) if planned else (np.nan, np.nan, np.nan)
        durations = [sum(conv.duration_to_seconds(m.points[-1].time_from_start)
                         for _, m in stages) for stages, _ in runs if stages is not None]
        rows.append([name, f'{len(planned)} / {feasible_count}',
                     100.0 * len(planned) / max(feasible_count, 1), median, p95,
                     float(np.median(durations)) if durations else np.nan,
                     sum(j[0] for j in judged),
                     1e3 * min((j[1] for j in judged), default=np.nan),
                     1e3 * max((j[2] for j in judged), default=np.nan)])
    write_table('pick_place', 'Pick and place: plan_pick_and_place against a chain by hand',
                ['planner', 'planned / feasible', 'planned [%]', 'median [ms]', 'p95 [ms]',
                 'median duration [s]', 'collisions (independent model)',
                 'least clearance [mm]', 'worst line error [mm]'], rows,
                f"""{args.tasks} random tasks (seed {args.seed}), {feasible_count} feasible (IK of
every stage end in 1 s). Times: the whole task, the node's by its client (DDS included), the
chain by hand in-process. Duration: the six stages' trajectories (10 % scaling, the node's
default). Collisions: replayed configurations (4 per segment of the controller's cubic) with
a pair the stage does not allow closer than 0, by the tests' own coal model; least clearance
over those pairs; line error: the straight stages' tip (yourdfpy) off the line between
their ends. Node log: {log}""")
    sys.stdout.flush()
    os._exit(0)  # skip OMPL's nanobind leak report at interpreter exit


if __name__ == '__main__':
    main()

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A client that shows a pick and place on the shipped Panda (``make demo-pick`` runs it).

It publishes the arm at rest, puts a table, a part standing on it and a shelf into the
node's planning scene, asks plan_pick_and_place to move the part onto the shelf, checks
every stage (it starts where the one before ended; forward kinematics puts the part where
it was asked to be; joint limits), says where the gripper must close and open, moves the
part in the node's scene as a gripper would have, and draws the task (``--picture``).
The node publishes the scene on scene_markers and the task's tip path on planned_path:
in RViz, add a MarkerArray and a Path display with the fixed frame panda_link0.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from dq_planner.params_file import chain_from_params_file
from dq_planner.plot import draw_task
from dq_planner.robot import RobotChain
from dq_planner.ros import conversions as conv
from dq_planner.ros import scene_messages
from dq_planner.ros.demo import DemoClient
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
from dq_planner_interfaces.msg import CollisionObject
from dq_planner_interfaces.srv import ApplyPlanningScene, PlanPickAndPlace
import numpy as np
import rclpy
from sensor_msgs.msg import JointState


HOME = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])  # the Panda's joints [rad]
# (size, centre) [m] in panda_link0: the table's top at 0.2 m, the shelf board's at 0.4 m.
TABLE = ((0.4, 0.4, 0.04), np.array([0.5, -0.2, 0.18]))
SHELF = ((0.3, 0.3, 0.04), np.array([0.5, 0.25, 0.38]))
PART = (0.04, 0.04, 0.08)
PICK_AT = np.array([0.5, -0.2, 0.24])  # standing on the table
PLACE_AT = np.array([0.5, 0.25, 0.44])  # standing on the shelf
OPEN, CLOSED = 0.04, 0.02  # each finger [m]: open, and closed on the 4 cm part
FINGER = 'panda_finger_joint1'
JOIN_TOLERANCE = 1e-9  # [rad] between one stage's end and the next one's start
PLACE_TOLERANCE = 1e-3  # [m] of the part's position at the place, by forward kinematics


def grasp_in_part() -> np.ndarray:
    """The tool from above, 2 cm below the part's top, its fingers on two of its faces."""
    grasp = np.diag([1.0, -1.0, -1.0, 1.0])
    grasp[2, 3] = PART[2] / 2 - 0.02
    return grasp


def boxes(base_link: str, *named: tuple[str, tuple, np.ndarray]) -> list[CollisionObject]:
    """Return a message per box named by (id, side lengths, centre in ``base_link``) [m]."""
    return scene_messages.messages_of_scene(PlanningScene(tuple(
        SceneObject(name, Pose(tuple(centre)), (Primitive('box', size),))
        for name, size, centre in named)), base_link)


def pick_request(client: DemoClient) -> PlanPickAndPlace.Request:
    """Move the part from the table onto the shelf, lifted 10 cm, approached over 8 cm."""
    place = np.eye(4)
    place[:3, 3] = PLACE_AT
    return PlanPickAndPlace.Request(
        object_id='part', grasps=[conv.matrix_to_pose(grasp_in_part())], approach_distance=0.08,
        lift_distance=0.1, place=client.stamped(place),
        open_gripper=JointState(name=[FINGER], position=[OPEN]),
        closed_gripper=JointState(name=[FINGER], position=[CLOSED]),
        supports=['table', 'shelf'], timeout=2.0)


def check_stages(chain: RobotChain, names: list[str], trajectories: list) -> bool:
    """Print each stage; return whether they join, keep the limits and place the part."""
    ok, start = True, HOME
    for name, msg in zip(names, trajectories):
        times, positions, _, _ = conv.trajectory_arrays(msg)
        joined = float(np.abs(positions[0] - start).max())
        within = bool(np.all((positions >= chain.lower) & (positions <= chain.upper)))
        tip = [chain.forward_kinematics(q)[:3, 3] for q in (positions[0], positions[-1])]
        print(f'  {name:9s} {len(times):3d} points over {times[-1]:5.2f} s, tip '
              f'{np.round(tip[0], 3).tolist()} -> {np.round(tip[-1], 3).tolist()}; joins the '
              f'stage before within {joined:.1e} rad; within limits: {within}')
        ok &= joined <= JOIN_TOLERANCE and within
        if name == 'approach':
            print('  -> close the gripper here (the part is grasped)')
        if name == 'place':
            part = chain.forward_kinematics(positions[-1]) @ np.linalg.inv(grasp_in_part())
            error = float(np.linalg.norm(part[:3, 3] - PLACE_AT))
            print(f'  -> open the gripper here: the part at {np.round(part[:3, 3], 4).tolist()}'
                  f' by forward kinematics, {error * 1e3:.3f} mm from the place asked')
            ok &= error <= PLACE_TOLERANCE
        start = positions[-1]
    return bool(ok)


def picture(chain: RobotChain, names: list[str], trajectories: list, output: Path) -> None:
    """Draw the stages' tip paths, the table, the shelf and the part at pick and place."""
    stages = [(name, np.array([chain.forward_kinematics(q)[:3, 3]
                               for q in conv.trajectory_arrays(msg)[1]]))
              for name, msg in zip(names, trajectories)]
    boxes = [('table', *TABLE), ('shelf', *SHELF), ('part (picked)', PART, PICK_AT),
             ('part (placed)', PART, PLACE_AT)]
    draw_task(stages, boxes, chain.base_link, 'pick the part from the table, place it on '
              'the shelf (plan_pick_and_place)', output)
    print(f'  picture: {output}')


def run(params_file: Path, output: Path | None) -> bool:
    """Run the pick and place against a node already started with ``params_file``."""
    chain, _ = chain_from_params_file(params_file)
    if chain.dof != len(HOME) or FINGER not in {j.name for j in chain.outside_joints}:
        print(f'demo-pick is written for the shipped Panda (7 joints and {FINGER}); '
              f'{params_file} has {chain.dof} joints')
        return False
    client = DemoClient(chain, HOME)
    scene = client.create_client(ApplyPlanningScene, 'apply_planning_scene')
    pick = client.create_client(PlanPickAndPlace, 'plan_pick_and_place')
    try:
        if not (scene.wait_for_service(timeout_sec=30.0)
                and pick.wait_for_service(timeout_sec=30.0)):
            print('the node did not offer apply_planning_scene and plan_pick_and_place')
            return False
        client.spin_until(lambda: False, timeout=0.5)  # the node sees a few joint states
        base = chain.base_link
        print('1. apply_planning_scene: a table, a 4 x 4 x 8 cm part standing on it, a shelf')
        added = client.call(scene, ApplyPlanningScene.Request(
            replace=True, collision_objects=boxes(base, ('table', *TABLE), ('shelf', *SHELF),
                                                  ('part', PART, PICK_AT))))
        if added is None or not added.success:
            print(f'  not applied: {None if added is None else added.message}')
            return False
        print('2. plan_pick_and_place: the part from the table onto the shelf')
        answer = client.call(pick, pick_request(client))
        if answer is None or not answer.success:
            print(f'  not planned: {None if answer is None else answer.message}')
            return False
        names, trajectories = list(answer.stage_names), list(answer.stage_trajectories)
        ok = check_stages(chain, names, trajectories)
        if output is not None:
            picture(chain, names, trajectories, output)
        print('3. apply_planning_scene: the part on the shelf, as the executed task leaves it')
        moved = client.call(scene, ApplyPlanningScene.Request(
            collision_objects=boxes(base, ('part', PART, PLACE_AT))))
        ok &= moved is not None and moved.success
        return bool(ok)
    finally:
        client.destroy_node()


def main(args: list[str] | None = None) -> int:
    """Parse the options, run the pick and place; return 0 when every answer was right."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', type=Path, required=True,
                        help='the params file the node was started with (config/panda.yaml)')
    parser.add_argument('--picture', type=Path, default=None,
                        help='write a PNG of the task here')
    options, ros_args = parser.parse_known_args(args)
    rclpy.init(args=ros_args)
    try:
        ok = run(options.params_file, options.picture)
    finally:
        rclpy.try_shutdown()
    print('demo-pick: all answers as expected' if ok else 'demo-pick: SOME ANSWERS WERE WRONG')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())

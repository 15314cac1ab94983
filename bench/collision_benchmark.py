# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Collision avoidance: the damped screw loop against OMPL's RRTConnect, same scenes, same run.

Seeded random scenes on the shipped robots: a start and a goal configuration clear of
themselves and of 1, 3 or 8 boxes placed across the straight line of the tip from the
start to the goal. Each planner gets the same budget and must produce a trajectory that
passes the trajectory contract, collision check included (what the node publishes):

- dq_planner screw loop: the screw loop with velocity dampers, timed, checked.
- dq_planner's pipeline: that loop, then (where it stalls) a collision-free IK solution and
  a straight or RRTConnect joint motion (:mod:`dq_planner.motion`).
- collision-blind: the same loop without dampers; the share of scenes where it would have
  published a trajectory in collision (the contract now refuses them).
- IK + RRTConnect: a collision-free IK solution closest to the start (dq_planner's IK,
  distance mode), then OMPL's RRTConnect in joint space with the same coal checks for
  states and motions, its path simplification, then the same timing and check: what
  MoveIt users run.

Also: the cost of one damper query (distances, witness points, rows) per step and of the
contract's collision check, as shares of planning time, and the step's QP solved by DAQP
against quadprog and proxsuite on the QPs of these plans.
Usage: python bench/collision_benchmark.py [--scenes N] [--seed S] [--budget SECONDS]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

from common import ERD, ROOT, stats_ms, write_table
from dq_planner import planner as planner_module
from dq_planner.clear_timing import time_clear_of
from dq_planner.config import CollisionConfig, TimingConfig
from dq_planner.ik import solve_ik
from dq_planner.joint_space import densify, path_is_clear
from dq_planner.motion import FALLBACK_BRANCHES, plan_motion
from dq_planner.params_file import chain_from_params_file, geometry_from_params_file
from dq_planner.planner import Avoidance, plan_to_pose
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
from dq_planner.step import constrained_step
from dq_planner.trajectory_contract import (check_trajectory, collision_samples, Limits,
                                            UnsafeTrajectoryError)
import numpy as np
from ompl_rrt import ompl_rrt_connect
import yaml


PARAMS = {'panda': ROOT / 'config/panda.yaml', 'ur5e': ROOT / 'config/ur5e.yaml'}
# example-robot-data's arms with their collision meshes and their own SRDFs: (name, URDF,
# SRDF, base, tip, acceleration limits [rad/s^2]). The Panda takes the shipped Panda's
# limits; the xArm7 and the UR5 publish none: UR's conservative 3.14 for both.
MESH_ROBOTS = (
    ('panda (example-robot-data, meshes)', 'panda_description/urdf/panda.urdf',
     'panda_description/srdf/panda.srdf', 'panda_link0', 'panda_hand_tcp', None),
    ('xarm7 (example-robot-data, meshes)', 'xarm_description/urdf/xarm7.urdf',
     'xarm_description/srdf/xarm7.srdf', 'link_base', 'link7', [3.14] * 7),
    ('ur5 (example-robot-data, meshes)', 'ur_description/urdf/ur5_robot.urdf',
     'ur_description/srdf/ur5.srdf', 'base_link', 'tool0', [3.14] * 6))


def mesh_robot_params(directory: Path) -> dict[str, Path]:
    """Write params files (the node's format) of MESH_ROBOTS; meshes found by package."""
    os.environ['ROS_PACKAGE_PATH'] = str(ERD.parent)  # holds the example-robot-data package
    shipped = yaml.safe_load((ROOT / 'config/panda.yaml').read_text())['/**']['ros__parameters']
    found = {}
    for k, (name, urdf, srdf, base, tip, accelerations) in enumerate(MESH_ROBOTS):
        params = {'urdf_path': str(ERD / urdf), 'srdf_path': str(ERD / srdf),
                  'base_link': base, 'tip_link': tip,
                  'acceleration_limits': accelerations or shipped['acceleration_limits']}
        found[name] = directory / f'mesh_robot{k}.yaml'
        found[name].write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
    return found


BOX_COUNTS = (1, 3, 8)
# What each scene is planned with: the damped screw loop, the same loop without the boxes,
# the collision-blind loop, IK + RRTConnect and the pipeline.
PLANNERS = ('screw', 'free', 'blind', 'ompl', 'pipeline')
# The baseline of the mesh robots (the collision issue: within 20 % of its success and time).
SHIPPED_PANDA = 'panda'
# How far a mesh robot's success and median may be from the shipped Panda's.
WITHIN = 0.2
COLLISION = CollisionConfig()
TIMING = TimingConfig(velocity_scaling=1.0, acceleration_scaling=1.0)


class Robot:
    """A shipped robot with its geometry and limits."""

    def __init__(self, name: str, params: Path) -> None:
        """Load the robot of a params file."""
        self.name = name
        self.chain, self.accelerations = chain_from_params_file(params)
        self.geometry = geometry_from_params_file(params, self.chain)
        self.limits = Limits(self.chain.lower, self.chain.upper, self.chain.velocity_limits,
                             self.accelerations)
        self.free = self.geometry.scene(PlanningScene())


def random_scene(robot: Robot, boxes: int, rng: np.random.Generator):
    """Return (q_start, q_goal, goal pose, scene, queries) with start and goal clear."""
    chain = robot.chain
    margin = COLLISION.safety_distance + 0.01
    for _ in range(1000):
        q0, qg = chain.random_configuration(rng, 2)
        if robot.free.clearance(q0) < margin or robot.free.clearance(qg) < margin:
            continue
        p0, pg = chain.forward_kinematics(q0)[:3, 3], chain.forward_kinematics(qg)[:3, 3]
        if np.linalg.norm(pg - p0) < 0.3:
            continue
        objects = []
        for k in range(boxes):
            s = rng.uniform(0.3, 0.7) if boxes > 1 else rng.uniform(0.4, 0.6)
            centre = p0 + s * (pg - p0) + rng.normal(0.0, 0.02, 3)
            size = tuple(rng.uniform(0.04, 0.12, 3))
            objects.append(SceneObject(f'box{k}', Pose(tuple(centre)),
                                       (Primitive('box', size),)))
        scene = PlanningScene(tuple(objects))
        queries = robot.geometry.scene(scene)
        if queries.clearance(q0) > margin and queries.clearance(qg) > margin:
            return q0, qg, chain.forward_kinematics(qg), scene, queries
    raise RuntimeError('no scene found')


def deadline_after(budget: float):
    """Return a should_stop for a budget [s] from now."""
    end = time.perf_counter() + budget
    return lambda: time.perf_counter() > end


def timed_and_checked(robot: Robot, path: np.ndarray, queries, timing: TimingConfig = TIMING):
    """Return the path timed as the node times it and checked as it publishes, or None.

    As the pipeline: a path whose straight segments come closer than the trajectory
    clearance is not timed; clear_timing.time_clear_of rests where the cubic would; the
    contract checks the result against that clearance.
    """
    clearance = COLLISION.trajectory_clearance
    if not path_is_clear(Avoidance(queries, COLLISION), path, clearance):
        return None
    try:
        timed = time_clear_of(path, robot.chain.velocity_limits, robot.accelerations, timing,
                              (robot.chain.lower, robot.chain.upper), queries, clearance)
        check_trajectory(robot.chain.joint_names, timed.times, timed.positions,
                         timed.velocities, np.zeros((0,)), robot.limits, queries, clearance)
    except UnsafeTrajectoryError:
        return None
    return timed


def checked(robot: Robot, path: np.ndarray, queries) -> tuple[bool, float, float, float]:
    """Time a path as the node does, check it with the contract (:func:`timed_and_checked`).

    Returns (passed, check time [s], clearance [m], duration [s]). The check time is the
    timing's and the contract's, which the node spends too; the clearance, the
    benchmark's own judgement, is measured after it and belongs to no planner's time.
    """
    started = time.perf_counter()
    timed = timed_and_checked(robot, path, queries)
    elapsed = time.perf_counter() - started
    if timed is None:
        return False, elapsed, np.nan, np.nan
    _, samples, _ = collision_samples(timed.times, timed.positions, timed.velocities,
                                      queries.motion_rates)
    return True, elapsed, min(queries.clearance(q) for q in samples), float(timed.times[-1])


class DamperClock:
    """Wraps a scene's damper query to time it."""

    def __init__(self, queries) -> None:
        """Replace ``queries.damper_rows`` by a timed call of it."""
        self.calls, self.seconds = 0, 0.0
        self._inner = queries.damper_rows
        queries.damper_rows = self

    def __call__(self, *args):
        """Run and time the query."""
        started = time.perf_counter()
        out = self._inner(*args)
        self.seconds += time.perf_counter() - started
        self.calls += 1
        return out


def run_dq(robot, q0, goal, queries, budget):
    """Return (success, seconds, clearance, deviation, damper s, damper calls, check s)."""
    clock = DamperClock(queries)
    started = time.perf_counter()
    plan = plan_to_pose(robot.chain, q0, goal, should_stop=deadline_after(budget),
                        avoidance=Avoidance(queries, COLLISION))
    del queries.damper_rows
    if not plan.success:
        return False, time.perf_counter() - started, np.nan, np.nan, clock.seconds, \
            clock.calls, 0.0
    planned = time.perf_counter() - started
    passed, check, clearance, _ = checked(robot, plan.path, queries)
    return (passed, planned + check, clearance, plan.screw_deviation, clock.seconds,
            clock.calls, check)


def run_pipeline(robot, q0, goal, queries, budget):
    """Return (success, seconds, clearance, duration) of the pipeline (screw, then joints)."""
    started = time.perf_counter()
    deadline = started + budget
    plan = plan_motion(robot.chain, q0, goal, should_stop=lambda: time.perf_counter() > deadline,
                       avoidance=Avoidance(queries, COLLISION), deadline=deadline)
    if not plan.result.success:
        return False, time.perf_counter() - started, np.nan, np.nan
    planned = time.perf_counter() - started
    passed, check, clearance, duration = checked(robot, plan.result.path, queries)
    return passed, planned + check, clearance, duration


def run_blind(robot, q0, goal, queries, budget) -> bool:
    """Return whether the collision-blind loop's plan would have been in collision."""
    plan = plan_to_pose(robot.chain, q0, goal, should_stop=deadline_after(budget))
    if not plan.success:
        return False
    return not checked(robot, plan.path, queries)[0]


def run_ompl(robot, q0, goal, queries, budget):
    """Return (success, seconds, clearance, duration) of IK + RRTConnect + simplification."""
    chain = robot.chain
    started = time.perf_counter()
    avoidance = Avoidance(queries, COLLISION)
    ik = solve_ik(chain, goal, q0, timeout=min(0.05, budget), mode='distance',
                  avoidance=avoidance, max_solutions=FALLBACK_BRANCHES)
    if not ik.success:
        return False, time.perf_counter() - started, np.nan, np.nan
    remaining = budget - (time.perf_counter() - started)
    states = ompl_rrt_connect(chain, q0, ik.q, avoidance, remaining) if remaining > 0 else None
    if states is None:
        return False, time.perf_counter() - started, np.nan, np.nan
    planned = time.perf_counter() - started
    passed, check, clearance, duration = checked(robot, densify(states), queries)
    return passed, planned + check, clearance, duration


def against_shipped(runs: dict, shipped: dict) -> list:
    """Return a mesh robot's success and median time over the shipped Panda's, by planner.

    For the pipeline and for IK + RRTConnect (runs as :func:`run_pipeline` and
    :func:`run_ompl` give them), then whether the pipeline is within WITHIN of the
    shipped Panda's in both.
    """
    out, within = [], True
    for planner in ('pipeline', 'ompl'):
        ratios = []
        for measure in (lambda r: np.mean([x[0] for x in r]),
                        lambda r: np.median([x[1] for x in r if x[0]] or [np.nan])):
            ratios.append(measure(runs[planner]) / measure(shipped[planner]))
        out += ratios
        if planner == 'pipeline':
            within = bool(ratios[0] >= 1 - WITHIN and ratios[1] <= 1 + WITHIN)
    return out + ['yes' if within else 'no']


def qp_table(problems) -> list[list]:
    """Rows comparing the step's QP solvers on recorded damper-step problems."""
    import proxsuite
    import quadprog
    rows = []
    reference = []
    started = time.perf_counter()
    for jacobian, twist, lower, upper, damping, a, b in problems:
        hessian = jacobian.T @ jacobian + damping * np.eye(jacobian.shape[1])
        constraints = np.vstack((-a, np.eye(len(lower)), -np.eye(len(lower)))).T
        reference.append(quadprog.solve_qp(hessian, jacobian.T @ twist, constraints,
                                           np.concatenate((-b, lower, -upper)))[0])
    quad = (time.perf_counter() - started) / len(problems)
    started = time.perf_counter()
    ours = [constrained_step(*p) for p in problems]
    daqp_time = (time.perf_counter() - started) / len(problems)
    started = time.perf_counter()
    prox = []
    for jacobian, twist, lower, upper, damping, a, b in problems:
        n = jacobian.shape[1]
        qp = proxsuite.proxqp.dense.QP(n, 0, len(b), True)
        qp.init(jacobian.T @ jacobian + damping * np.eye(n), -jacobian.T @ twist, None, None,
                a, np.full(len(b), -1e20), b, lower, upper)
        qp.solve()
        prox.append(qp.results.x.copy())
    prox_time = (time.perf_counter() - started) / len(problems)
    for name, seconds, solutions in (('DAQP (used)', daqp_time, ours),
                                     ('quadprog', quad, reference),
                                     ('proxsuite dense', prox_time, prox)):
        gap = max(float(np.abs(x - r).max()) for x, r in zip(solutions, reference))
        rows.append([name, 1e6 * seconds, seconds / daqp_time, gap])
    return rows


def record_problems(robot, scenes, limit=3000):
    """Return damper-step QPs (those with rows) met while planning ``scenes``."""
    problems = []
    original = planner_module.constrained_step

    def recording(jacobian, twist, lower, upper, damping, rows, bounds, posture=None):
        if len(rows) and len(problems) < limit:
            problems.append((jacobian.copy(), twist.copy(), lower.copy(), upper.copy(),
                             damping, rows.copy(), bounds.copy()))
        return original(jacobian, twist, lower, upper, damping, rows, bounds, posture)

    planner_module.constrained_step = recording
    try:
        for q0, _, goal, _, queries in scenes:
            plan_to_pose(robot.chain, q0, goal, avoidance=Avoidance(queries, COLLISION))
    finally:
        planner_module.constrained_step = original
    return problems


def main() -> None:
    """Run every robot and box count; write bench/results/collision.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=25, help='scenes per robot and count')
    parser.add_argument('--seed', type=int, default=13)
    parser.add_argument('--budget', type=float, default=1.0, help='planning budget [s]')
    args = parser.parse_args()
    rows, cost_rows, problems, versus = [], [], [], []
    params = {**PARAMS, **mesh_robot_params(Path(tempfile.mkdtemp()))}
    robots = [Robot(name, path) for name, path in params.items()]
    found = {}  # (robot, boxes): (scenes, {planner: runs})
    for boxes in BOX_COUNTS:
        for robot in robots:
            rng = np.random.default_rng(args.seed + boxes)
            found[robot.name, boxes] = (
                [random_scene(robot, boxes, rng) for _ in range(args.scenes)],
                {planner: [] for planner in PLANNERS})
        # Scene by scene, robot by robot: a machine whose speed drifts during the run
        # slows every robot and planner alike, so their ratios hold.
        for i in range(args.scenes):
            for robot in robots:
                scenes, runs = found[robot.name, boxes]
                q0, _, goal, _, queries = scenes[i]
                runs['screw'].append(run_dq(robot, q0, goal, queries, args.budget))
                runs['free'].append(run_dq(robot, q0, goal, robot.free, args.budget)[0])
                runs['blind'].append(run_blind(robot, q0, goal, queries, args.budget))
                runs['ompl'].append(run_ompl(robot, q0, goal, queries, args.budget))
                runs['pipeline'].append(run_pipeline(robot, q0, goal, queries, args.budget))
    for robot in robots:
        name = robot.name
        for boxes in BOX_COUNTS:
            scenes, runs = found[name, boxes]
            dq, free, blind = runs['screw'], runs['free'], runs['blind']
            for label, planned in (('dq_planner screw loop', dq),
                                   ('dq_planner pipeline', runs['pipeline']),
                                   ('IK + RRTConnect', runs['ompl'])):
                ok = [r for r in planned if r[0]]
                times = [r[1] for r in ok] or [np.nan]
                _, median, p95 = stats_ms(times)
                clearance = min((r[2] for r in ok), default=np.nan)
                deviation = (np.median([r[3] for r in ok]) if label.endswith('loop') and ok
                             else np.nan)
                screw = label.endswith('loop')
                rows.append([name, boxes, label, f'{100 * len(ok) / len(planned):.0f} %',
                             f'{100 * np.mean(free):.0f} %' if screw else '', median, p95,
                             1e3 * clearance, 1e3 * deviation,
                             f'{100 * np.mean(blind):.0f} %' if screw else ''])
            damper_s = sum(r[4] for r in dq)
            calls = sum(r[5] for r in dq)
            plan_s = sum(r[1] for r in dq)
            check_s = sum(r[6] for r in dq)
            cost_rows.append([name, boxes, 1e6 * damper_s / max(calls, 1),
                              f'{100 * damper_s / plan_s:.0f} %',
                              f'{100 * check_s / plan_s:.0f} %'])
            if boxes == 3 and name in PARAMS:
                problems += record_problems(robot, scenes)
            if name not in PARAMS:
                versus.append([name, boxes, *against_shipped(
                    runs, found[SHIPPED_PANDA, boxes][1])])
    notes = f"""
{args.scenes} seeded scenes per robot and box count (seed {args.seed}); each planner has a
budget of {args.budget:g} s and succeeds only with a trajectory that passes the trajectory
contract, collision check included (timed at full scaling as the node times them: coming
to rest where the controller's cubic would come closer than the safety distance,
{1e3 * COLLISION.trajectory_clearance:g} mm). Times include timing and the check.
Clearance: the smallest distance between any pair, over the trajectory replayed as the
controller's cubic, sampled so that no link point moves more than 1 cm between samples
(safety distance {1e3 * COLLISION.safety_distance:g} mm; dq_planner's IK and OMPL's state
checks reject configurations closer than the planning distance,
{1e3 * COLLISION.planning_distance:g} mm). Deviation: the median over successful plans
of the largest distance of the tip from the straight screw. Without the boxes: the same start
and goal with self-collision only, the share the screw loop reaches (its failures there
are the loop's own: joint limits, singularities, self-collision; the planning-pipeline
issue adds a joint-space fallback for them). Blind in collision: scenes where the
collision-blind loop reaches the goal through a box (the contract refuses those now).
OMPL: RRTConnect (bench/ompl_rrt.py: motions checked at a few cm of link
motion), then simplifySolution, to the one collision-free IK solution closest to the start
(dq_planner's IK, distance mode: the closest of the first {FALLBACK_BRANCHES} distinct
solutions, at most 50 ms, as the pipeline's fallback takes it). The mesh robots:
example-robot-data's, each with its collision meshes and its SRDF (its Panda the same arm
as the shipped one, its fingers shut, at zero)."""
    write_table('collision', 'Collision avoidance: damped screw loop against IK + RRTConnect',
                ['robot', 'boxes', 'planner', 'success', 'without the boxes', 'median [ms]',
                 'p95 [ms]',
                 'min clearance [mm]', 'deviation [mm]', 'blind in collision'], rows, notes)
    write_table('collision_mesh_robots',
                'Collision avoidance: the mesh robots against the shipped Panda',
                ['robot', 'boxes', 'pipeline success / Panda', 'pipeline median / Panda',
                 'RRTConnect success / Panda', 'RRTConnect median / Panda',
                 f'pipeline within {100 * WITHIN:.0f} %'], versus,
                f"From the runs of collision.md: each mesh robot's success rate and median "
                f"time over the shipped Panda's (with its meshes) with as many boxes, same "
                f'run, the robots planned scene by scene in turn. Within: success at least '
                f"{1 - WITHIN:g}x and median at most {1 + WITHIN:g}x the Panda's (the "
                f"collision issue's target). Each robot has its own {args.scenes} random "
                f"scenes, so a ratio also holds how hard its scenes are: see RRTConnect's.")
    write_table('collision_cost', 'Collision avoidance: what the checks cost (dq_planner)',
                ['robot', 'boxes', 'damper query per step [us]', 'share of planning time',
                 'contract collision check, share'], cost_rows,
                'Damper query: distances of the pairs whose bounding spheres are within the '
                'influence distance, witness points, normals and Jacobian rows. Shares are of '
                'the total time of the successful and failed plans of the row.')
    write_table('collision_qp', "Collision avoidance: the step's QP solvers",
                ['solver', 'per step [us]', 'time / DAQP', 'largest difference from quadprog'],
                qp_table(problems),
                f'{len(problems)} damper-step QPs recorded from the 3-box scenes of both robots '
                '(box and damper rows), each solved through Python by each solver.')
    sys.stdout.flush()
    # OMPL's nanobind bindings report "leaked" objects at interpreter exit: skip the report.
    os._exit(0)


if __name__ == '__main__':
    main()

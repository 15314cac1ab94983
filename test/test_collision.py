# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Collision geometry, distances, damper rows and the avoiding loop, checked independently.

Clearances are compared with :mod:`scene_geometry` (coal shapes from the URDF placed by
yourdfpy); damper rows with finite differences of those distances; the QP step with
quadprog; the contract's sampling with the motion of the shapes themselves.
"""

import pickle
import warnings

import coal
from conftest import ARMS, ERD, URDF_DIR
import daqp  # noqa: F401 (the step's solver must be installed)
from dq_planner import load_chain
from dq_planner.cartesian import plan_cartesian_path
from dq_planner.collision import RobotGeometry
from dq_planner.config import CollisionConfig, PlannerConfig
from dq_planner.errors import StartStateInCollisionError, UrdfError
from dq_planner.ik import solve_ik
from dq_planner.joint_space import densify, MAX_JOINT_STEP, path_is_clear
from dq_planner.mesh_files import check_meshes, package_directories
from dq_planner.motion import Motion, plan_motion
from dq_planner.planner import (Avoidance, BEST_ERROR_ITERATIONS, DETOUR_ITERATIONS,
                                plan_to_pose, PlanStatus, PROGRESS_FRACTION, PROGRESS_LENGTH)
from dq_planner.scene import ObjectChange, Operation, PlanningScene, Pose, Primitive, SceneObject
from dq_planner.step import _within, constrained_step
from dq_planner.timing import time_parametrize
from dq_planner.trajectory_contract import (check_trajectory, COLLISION_SAMPLE_MOTION,
                                            collision_samples, Limits, UnsafeTrajectoryError)
from lxml import etree
import numpy as np
import pinocchio as pin
import pytest
import quadprog
from scene_geometry import ArmGeometry, box
import yourdfpy


PANDA_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
UR5E_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint')
PANDA_READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
SHIPPED = {
    'panda': (PANDA_JOINTS, [PANDA_READY, np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])],
              # elbow folded shut: the hand meets the upper arm
              np.array([0.0, 0.3, 0.0, -3.0, 0.0, 0.3, 0.0])),
    'ur5e': (UR5E_JOINTS, [np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]), np.zeros(6)],
             # elbow folded shut: the wrist meets the upper arm
             np.array([0.0, -1.57, 3.0, 0.0, 0.0, 0.0])),
}


def srdf_pairs(name):
    """The link pairs the shipped SRDF disables, read here with a regular expression."""
    import re
    text = (URDF_DIR / f'{name}.srdf').read_text()
    return {frozenset(m) for m in re.findall(r'link1="([^"]+)" link2="([^"]+)"', text)}


@pytest.fixture(scope='module')
def geometries(chains):
    """The shipped robots' collision geometry, with their SRDFs."""
    return {name: RobotGeometry(chains[name], srdf_xml=(URDF_DIR / f'{name}.srdf').read_text())
            for name in SHIPPED}


def adjacent_links(urdf_path):
    """Link pairs joined by a movable joint (after merging links joined by fixed joints)."""
    import yourdfpy
    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False, build_scene_graph=False)
    body = {link.name: link.name for link in robot.robot.links}
    parent = {j.child: j for j in robot.robot.joints}

    def root(link):
        while link in parent and parent[link].type == 'fixed':
            link = parent[link].parent
        return link

    bodies = {link: root(link) for link in body}
    pairs = set()
    for joint in robot.robot.joints:
        if joint.type != 'fixed':
            pairs.add(frozenset((bodies[joint.parent], bodies[joint.child])))
    return bodies, pairs


def checked_pairs(name):
    """The link pairs that should be checked: not the same body, not adjacent, not in SRDF."""
    path = ARMS[name][0]
    bodies, adjacent = adjacent_links(path)
    arm = ArmGeometry(path, ARMS[name][1])
    links = sorted({link for link, _, _ in arm.shapes})
    disabled = srdf_pairs(name)
    return arm, [(a, b) for i, a in enumerate(links) for b in links[i + 1:]
                 if bodies[a] != bodies[b]
                 and frozenset((bodies[a], bodies[b])) not in adjacent
                 and frozenset((a, b)) not in disabled]


@pytest.mark.parametrize('name', list(SHIPPED))
def test_home_poses_are_clear_and_a_folded_elbow_collides(geometries, name):
    joints, homes, folded = SHIPPED[name]
    scene = geometries[name].scene(PlanningScene())
    arm, pairs = checked_pairs(name)
    for q in homes:
        assert scene.clearance(q) > 0.02
        assert arm.self_clearance(joints, q, pairs) > 0.02
    assert scene.closest(folded, within=0.0) is not None
    assert arm.self_clearance(joints, folded, pairs) < 0.0


@pytest.mark.parametrize('name', list(SHIPPED))
def test_self_clearance_agrees_with_an_independent_coal_model(geometries, name):
    joints = SHIPPED[name][0]
    scene = geometries[name].scene(PlanningScene())
    arm, pairs = checked_pairs(name)
    rng = np.random.default_rng(3)
    for q in geometries[name].chain.random_configuration(rng, 150):
        ours = scene.clearance(q)
        theirs = arm.self_clearance(joints, q, pairs)
        assert ours == pytest.approx(theirs, abs=1e-6)


def test_clearance_to_a_box_agrees_with_an_independent_coal_model(geometries):
    scene_objects = PlanningScene().apply([ObjectChange(Operation.ADD, SceneObject(
        'box', Pose((0.4, 0.1, 0.3), (np.cos(0.3), 0.0, 0.0, np.sin(0.3))),
        (Primitive('box', (0.2, 0.1, 0.3)),)))])
    rotated = np.eye(4)
    rotated[:3, :3] = [[np.cos(0.6), -np.sin(0.6), 0], [np.sin(0.6), np.cos(0.6), 0], [0, 0, 1]]
    rotated[:3, 3] = (0.4, 0.1, 0.3)
    obstacle = [(box((0.2, 0.1, 0.3), (0, 0, 0))[0], rotated)]
    geometry = RobotGeometry(geometries['panda'].chain, CollisionConfig(self_collision=False))
    scene = geometry.scene(scene_objects)
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    rng = np.random.default_rng(4)
    for q in geometry.chain.random_configuration(rng, 100):
        # the base link does not move: it is not checked against the scene
        expected = arm.clearance(PANDA_JOINTS, q, obstacle, exclude=('panda_link0',))
        assert scene.clearance(q) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize('opening', [0.0, 0.013, 0.04])
def test_the_fingers_are_placed_where_the_scene_says(geometries, opening):
    # Bug tried: the scene's joint_positions ignored (the fingers stay shut): every opening
    # but 0 disagrees with the tests' model, which opens its own fingers by yourdfpy's FK.
    tcp = geometries['panda'].chain.forward_kinematics(PANDA_READY)
    cube = PlanningScene((SceneObject('cube', Pose(tuple(tcp[:3, 3])),
                                      (Primitive('box', (0.02, 0.02, 0.02)),)),),
                         (('panda_finger_joint1', opening),))
    scene = RobotGeometry(geometries['panda'].chain,
                          CollisionConfig(self_collision=False)).scene(cube)
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0', {'panda_finger_joint1': opening})
    obstacle = [box((0.02, 0.02, 0.02), tcp[:3, 3])]
    rng = np.random.default_rng(5)
    near = PANDA_READY + rng.normal(scale=0.05, size=(40, 7))
    for q in near:
        expected = arm.clearance(PANDA_JOINTS, q, obstacle, exclude=('panda_link0',))
        # GJK on the hand's two polytopes (qhull's and the mesh's own faces): within 10 um
        assert scene.clearance(q) == pytest.approx(expected, abs=1e-5)
    assert (scene.clearance(PANDA_READY) > 0.02) == (opening == 0.04)  # open: 2 cm around


def test_allowed_contacts_leave_out_those_pairs_only(geometries):
    # A bar held in the hand rests on a table under the hand; the hand's fingers touch a
    # cube. Bug tried: held objects' pairs with world objects kept whatever the allowance
    # (the part still meets the table with it allowed).
    tcp = geometries['panda'].chain.forward_kinematics(PANDA_READY)
    below = tcp[:3, 3] - [0.0, 0.0, 0.03]
    fingers = ('panda_leftfinger', 'panda_rightfinger')
    bar = SceneObject('bar', Pose((0.0, 0.0, 0.1034)), (Primitive('box', (0.02, 0.02, 0.05)),),
                      attach_link='panda_hand', touch_links=fingers)
    table = SceneObject('table', Pose(tuple(below)), (Primitive('box', (0.3, 0.3, 0.02)),))
    cube = SceneObject('cube', Pose(tuple(tcp[:3, 3])),
                       (Primitive('box', (0.03, 0.03, 0.03)),))
    geometry = geometries['panda']

    def closest(*allowed):
        scene = geometry.scene(PlanningScene((bar, table, cube), (), allowed))
        contact = scene.closest(PANDA_READY, within=0.0)
        return None if contact is None else {contact.first, contact.second}

    assert closest() is not None
    everything = (('bar', 'table'), ('cube', 'panda_leftfinger'),
                  ('cube', 'panda_rightfinger'), ('bar', 'cube'))
    assert closest(*everything) is None
    for left_out in everything:  # each allowance only removes its own pair
        kept = closest(*(pair for pair in everything if pair != left_out))
        assert kept is not None and {n.strip("'").split('[')[0] for n in kept} == set(left_out)


@pytest.mark.parametrize('name', list(SHIPPED))
def test_first_contact_finds_the_first_sample_in_collision(geometries, name):
    # Conservative advancement skips samples; its answer must be the first sample whose
    # independent clearance is below the threshold, every sample checked.
    joints, _, folded = SHIPPED[name]
    geometry = geometries[name]
    scene = geometry.scene(PlanningScene())
    arm, pairs = checked_pairs(name)
    rng = np.random.default_rng(6)
    found = 0
    for _ in range(12):
        a = geometry.chain.random_configuration(rng)
        b = folded if rng.random() < 0.5 else geometry.chain.random_configuration(rng)
        samples = a + (b - a) * np.linspace(0.0, 1.0, 150)[:, None]
        steps = np.abs(np.diff(samples, axis=0)).max(axis=0)
        for within in (0.0, 0.02):
            expected = next((i for i, q in enumerate(samples)
                             if arm.self_clearance(joints, q, pairs) < within), None)
            got = scene.first_contact(samples, steps, within)
            assert (None if got is None else got[0]) == expected
            if got is not None:
                found += 1
                assert got[1].clearance < within
    assert found >= 6  # the test met collisions, not only clear lines


def test_first_contact_finds_the_first_sample_touching_a_box(geometries):
    scene_objects = PlanningScene().apply([ObjectChange(Operation.ADD, SceneObject(
        'box', Pose((0.45, 0.0, 0.4), (1.0, 0.0, 0.0, 0.0)),
        (Primitive('box', (0.1, 0.6, 0.1)),)))])
    geometry = RobotGeometry(geometries['panda'].chain, CollisionConfig(self_collision=False))
    scene = geometry.scene(scene_objects)
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    obstacle = [(box((0.1, 0.6, 0.1), (0, 0, 0))[0], np.array(
        [[1, 0, 0, 0.45], [0, 1, 0, 0.0], [0, 0, 1, 0.4], [0, 0, 0, 1.0]]))]
    rng = np.random.default_rng(8)
    found = 0
    for _ in range(12):
        a, b = geometry.chain.random_configuration(rng, 2)
        samples = a + (b - a) * np.linspace(0.0, 1.0, 120)[:, None]
        expected = next((i for i, q in enumerate(samples) if arm.clearance(
            PANDA_JOINTS, q, obstacle, exclude=('panda_link0',)) < 0.01), None)
        got = scene.first_contact(samples, np.abs(np.diff(samples, axis=0)).max(axis=0), 0.01)
        assert (None if got is None else got[0]) == expected
        found += got is not None
        # the straight segment a -> b as the joint-space planner checks it, two points only
        straight = path_is_clear(Avoidance(scene, CollisionConfig()), np.array([a, b]), 0.01)
        assert straight == (expected is None)
    assert found >= 3


def test_yes_or_no_checks_leave_naming_the_pair_to_what_reports_it(geometries, monkeypatch):
    # Naming the pair (closest: an exact query of every pair the bounds cannot clear) is
    # for a message: the joint-space planner's segment checks never need it, and IK
    # names only its first colliding solution's. Bugs tried: path_is_clear through
    # first_contact (closest at every colliding segment); IK asking closest of every
    # solution (the counts below fail).
    geometry = geometries['panda']
    chain = geometry.chain
    tcp = chain.tip_pose(PANDA_READY).to_matrix()
    scene = geometry.scene(PlanningScene((SceneObject(
        'ball', Pose(tuple(tcp[:3, 3]), (1.0, 0.0, 0.0, 0.0)), (Primitive('sphere', (0.03,)),)),)))
    asked = []
    closest = scene.closest
    monkeypatch.setattr(scene, 'closest', lambda q, within=np.inf: asked.append(q) or closest(
        q, within))
    avoidance = Avoidance(scene, CollisionConfig())
    assert not path_is_clear(avoidance, np.array([chain.center, PANDA_READY]))
    assert not asked
    result = solve_ik(chain, tcp, PANDA_READY, timeout=0.3, mode='distance',
                      avoidance=avoidance)
    assert not result.success and "'ball'" in result.message, result.message
    assert result.attempts > 1 and len(asked) == 1


def test_a_contact_at_the_threshold_is_still_named(geometries, monkeypatch):
    # A check decides "closer" by coal's margin query, its message names the pair by
    # coal's distance: at the threshold, to coal's tolerance, they may disagree, and the
    # message must still name a pair. The tie is forced here (closest finds none within).
    # Bug tried: contact_at as closest(q, within) alone (AttributeError on None, in the
    # contract's message and in the Cartesian path's stop).
    geometry = geometries['panda']
    chain = geometry.chain
    tcp = chain.tip_pose(PANDA_READY).to_matrix()

    def ball_at(z):
        scene = geometry.scene(PlanningScene((SceneObject('ball', Pose(
            (tcp[0, 3], tcp[1, 3], z), (1.0, 0.0, 0.0, 0.0)), (Primitive('sphere', (0.03,)),)),)))
        closest = scene.closest
        monkeypatch.setattr(scene, 'closest', lambda q, within=np.inf: None if within < np.inf
                            else closest(q))
        return scene

    limits = Limits(chain.lower, chain.upper, chain.velocity_limits, np.full(7, 5.0))
    at_rest = np.array([PANDA_READY, PANDA_READY])
    with pytest.raises(UnsafeTrajectoryError, match="in collision .*'ball'"):
        check_trajectory(chain.joint_names, np.array([0.0, 1.0]), at_rest, np.zeros((2, 7)),
                         np.zeros((0,)), limits, ball_at(tcp[2, 3]), 0.005)
    below = tcp.copy()
    below[2, 3] -= 0.15
    path = plan_cartesian_path(chain, PANDA_READY, [below],
                               avoidance=Avoidance(ball_at(tcp[2, 3] - 0.1), CollisionConfig()))
    assert "'ball'" in path.message, path.message


def test_padding_takes_from_every_clearance(geometries):
    chain = geometries['panda'].chain
    srdf = (URDF_DIR / 'panda.srdf').read_text()
    padded = RobotGeometry(chain, CollisionConfig(padding=0.01), srdf).scene(PlanningScene())
    plain = geometries['panda'].scene(PlanningScene())
    for q in chain.random_configuration(np.random.default_rng(5), 20):
        assert padded.clearance(q) == pytest.approx(plain.clearance(q) - 0.02, abs=1e-9)


def test_sampled_pairs_disable_only_pairs_never_or_always_in_collision(chains):
    chain = chains['panda']
    everything = RobotGeometry(chain)  # no SRDF: every non-adjacent pair
    sampled = RobotGeometry(chain, CollisionConfig(sampled_pairs=500))
    assert len(sampled.self_pairs) < len(everything.self_pairs)
    scene = everything.scene(PlanningScene())
    rng = np.random.default_rng(0)
    hits = np.zeros(len(everything.self_pairs), dtype=int)
    for q in chain.random_configuration(rng, 500):
        hits += scene.self_collisions(q)
    kept = {frozenset((everything.names[a], everything.names[b])) for a, b in sampled.self_pairs}
    for (a, b), n in zip(everything.self_pairs, hits):
        pair = frozenset((everything.names[a], everything.names[b]))
        assert (pair in kept) == (0 < n < 500)


def test_the_geometry_survives_pickling_with_its_pairs(geometries):
    geometry = geometries['panda']
    copy = pickle.loads(pickle.dumps(geometry))
    assert copy.self_pairs == geometry.self_pairs and copy.names == geometry.names
    q = PANDA_READY
    assert copy.scene(PlanningScene()).clearance(q) == geometry.scene(PlanningScene()).clearance(q)


def test_meshes_resolve_through_the_ament_index_and_a_missing_one_is_named(tmp_path):
    urdf = (ERD / 'robots/ur_description/urdf/ur5_robot.urdf').read_text()
    prefix = ERD.parent.parent  # .../cmeel.prefix, which holds share/example-robot-data
    dirs = package_directories({'AMENT_PREFIX_PATH': str(prefix)})
    check_meshes(urdf, dirs)
    chain = load_chain(urdf, 'base_link', 'tool0')
    geometry = RobotGeometry(chain, package_dirs=dirs)
    assert len(geometry.names) >= 6
    with pytest.raises(UrdfError, match="package 'example-robot-data' is not found"):
        check_meshes(urdf, [str(tmp_path)])
    broken = urdf.replace('collision/shoulder.stl', 'collision/no_such_mesh.stl')
    with pytest.raises(UrdfError, match='no_such_mesh.stl'):
        RobotGeometry(load_chain(broken, 'base_link', 'tool0'), package_dirs=dirs)


def _distance(arm, q, obstacle):
    return arm.clearance(PANDA_JOINTS, q, obstacle)


def test_damper_rows_are_the_distance_gradient(geometries):
    """Each row is -d(distance)/dq: checked by central differences of the coal model."""
    centre = (0.35, 0.0, 0.35)
    scene = RobotGeometry(geometries['panda'].chain, CollisionConfig(self_collision=False)) \
        .scene(PlanningScene((SceneObject('ball', Pose(centre),
                                          (Primitive('sphere', (0.05,)),)),)))
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    import coal
    ball = [(coal.Sphere(0.05), box((1, 1, 1), centre)[1])]
    config = CollisionConfig(influence_distance=0.5)
    rng = np.random.default_rng(6)
    checked = 0
    for q in geometries['panda'].chain.random_configuration(rng, 60):
        rows, bounds, closest = scene.damper_rows(q, config)
        order = np.argsort(bounds)  # the bound grows with the distance: closest pair first
        if (closest is None or closest.clearance < 0.01
                or (len(rows) > 1 and bounds[order[1]] - bounds[order[0]] < 0.01)):
            continue  # the closest body must be clear of the next one for a gradient
        gradient = np.array([(_distance(arm, q + e, ball) - _distance(arm, q - e, ball)) / 2e-6
                             for e in np.eye(7) * 1e-6])
        assert np.allclose(rows[order[0]], -gradient, atol=2e-4)
        assert bounds[order[0]] == pytest.approx(config.damper_gain
                                                 * (closest.clearance - config.planning_distance))
        checked += 1
    assert checked >= 5


def step_problem(panda, rng):
    """A random collision-step problem: (J, twist, three damper rows, bounds, step box)."""
    _, _, jacobian = panda.pose_and_jacobian(panda.random_configuration(rng))
    twist = rng.normal(size=6) * 0.02
    rows = rng.normal(size=(3, 7))
    bounds = np.abs(rng.normal(size=3)) * 1e-3
    return jacobian, twist, rows, bounds, np.full(7, -0.1), np.full(7, 0.1)


def test_the_constrained_step_is_the_qp_optimum(panda):
    # Bug tried: the QP skipped when the box's step keeps any row instead of every row
    # (np.any): the steps leave quadprog's optimum.
    rng = np.random.default_rng(7)
    binding = []
    for i in range(100):
        jacobian, twist, rows, bounds, lower, upper = step_problem(panda, rng)
        bounds = bounds * (1.0 if i % 2 else 30.0)  # every other problem: rows that may not bind
        step = constrained_step(jacobian, twist, lower, upper, 1e-4, rows, bounds)
        hessian = jacobian.T @ jacobian + 1e-4 * np.eye(7)
        constraints = np.vstack((-rows, np.eye(7), -np.eye(7))).T
        expected = quadprog.solve_qp(hessian, jacobian.T @ twist, constraints,
                                     np.concatenate((-bounds, lower, -upper)))[0]
        assert np.allclose(step, expected, atol=1e-8)
        assert np.all(rows @ step <= bounds + 1e-9)
        binding.append(bool(np.any(rows @ expected > bounds - 1e-9)))
    assert 10 < sum(binding) < 90  # both kinds were tried: rows binding and rows slack


def test_the_posture_pull_keeps_the_dampers_and_the_task(panda):
    # With the posture pull active (the loop's default), the step is the QP optimum plus
    # the largest part of the null-space posture step that keeps every damper row and the
    # box. Bug tried: the damper rows left out of _within (the posture step then broke a
    # row in 27 of these 50 problems; the quadprog test above runs without posture).
    rng = np.random.default_rng(11)
    pulled = 0
    for _ in range(50):
        jacobian, twist, rows, bounds, lower, upper = step_problem(panda, rng)
        posture = rng.normal(size=7) * 0.05
        plain = constrained_step(jacobian, twist, lower, upper, 1e-4, rows, bounds)
        step = constrained_step(jacobian, twist, lower, upper, 1e-4, rows, bounds, posture)
        assert np.all(rows @ step <= bounds + 1e-9)
        assert np.all(step >= lower - 1e-12) and np.all(step <= upper + 1e-12)
        added = step - plain
        assert np.allclose(jacobian @ added, 0.0, atol=1e-9)  # the tip's motion is kept
        # the part added is the null-space posture step, scaled by some alpha in [0, 1]
        projected = posture - np.linalg.pinv(jacobian) @ (jacobian @ posture)
        alpha = float(added @ projected / (projected @ projected))
        assert -1e-9 <= alpha <= 1.0 + 1e-9
        assert np.allclose(added, alpha * projected, atol=1e-9)
        pulled += alpha > 1e-6
    # Mostly a row is active at the optimum and blocks the pull; in 6 of these 50 it moves
    # the step (the others check that a blocked pull adds nothing).
    assert pulled >= 5


def test_the_posture_scaling_is_exact_for_rates_too_small_to_divide_by():
    # A damper row or box side the posture motion barely moves along (rate 1e-310):
    # slack / rate overflowed ("RuntimeWarning: overflow encountered in divide", seen in
    # the node log on xArm7). Bug tried: the division over every constraint, as before
    # (the warning, raised as an error here).
    rng = np.random.default_rng(5)
    for case in range(200):
        motion, step = rng.normal(size=4) * 0.1, rng.normal(size=4) * 0.01
        motion[case % 4] = 1e-310 if case % 2 else -1e-310
        lower, upper = np.full(4, -0.05), np.full(4, 0.05)
        rows = rng.normal(size=(3, 4))
        rows[0] = 0.0
        rows[0, case % 4] = 1.0  # a row along the tiny component: rate 1e-310
        bounds = rows @ step + np.abs(rng.normal(size=3)) * 0.01
        with warnings.catch_warnings():
            warnings.simplefilter('error')
            scaled = _within(motion, step, lower, upper, rows, bounds)
        # Independently: the largest alpha on a fine grid keeping everything feasible.
        grid = np.linspace(0.0, 1.0, 2001)
        feasible = [a for a in grid if np.all(step + a * motion <= upper + 1e-15)
                    and np.all(step + a * motion >= lower - 1e-15)
                    and np.all(rows @ (step + a * motion) <= bounds + 1e-15)]
        alpha = float(scaled @ motion / (motion @ motion))
        assert feasible[-1] - 1e-9 <= alpha < feasible[-1] + 1.0 / 2000
        assert np.all(rows @ (step + scaled) <= bounds + 1e-12)


def box_scene(centre, size=(0.1, 0.05, 0.1)):
    return PlanningScene((SceneObject('shelf', Pose(tuple(centre)),
                                      (Primitive('box', tuple(size)),)),))


def shelf_on_the_way(geometry):
    """(goal 40 cm along y from the TCP at READY, avoidance of a shelf halfway, its centre)."""
    start = geometry.chain.forward_kinematics(PANDA_READY)
    goal = start.copy()
    goal[1, 3] += 0.4
    centre = start[:3, 3] + (0.0, 0.2, 0.03)
    return goal, Avoidance(geometry.scene(box_scene(centre)), CollisionConfig()), centre


def test_the_loop_goes_around_a_box_on_the_screw(geometries):
    chain = geometries['panda'].chain
    goal, avoidance, centre = shelf_on_the_way(geometries['panda'])
    scene = avoidance.scene
    result = plan_to_pose(chain, PANDA_READY, goal, avoidance=avoidance)
    assert result.success, result.message
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    obstacle = [box((0.1, 0.05, 0.1), centre)]
    assert min(arm.clearance(PANDA_JOINTS, q, obstacle) for q in result.path) > 0.003
    assert result.screw_deviation > 0.05
    blind = plan_to_pose(chain, PANDA_READY, goal)
    assert blind.success and blind.screw_deviation < 0.002
    assert min(arm.clearance(PANDA_JOINTS, q, obstacle) for q in blind.path) < 0.0
    # The contract refuses the blind plan as the controller would run it, not the other.
    accelerations = np.full(7, 5.0)
    limits = Limits(chain.lower, chain.upper, chain.velocity_limits * 0.1, accelerations * 0.1)
    for plan, safe in ((result, True), (blind, False)):
        timed = time_parametrize(plan.path, chain.velocity_limits, accelerations, None,
                                 (chain.lower, chain.upper))
        args = (chain.joint_names, timed.times, timed.positions, timed.velocities,
                np.zeros((0,)), limits, scene)
        if safe:
            check_trajectory(*args)
        else:
            with pytest.raises(UnsafeTrajectoryError, match="in collision .*'shelf'"):
                check_trajectory(*args)


@pytest.mark.parametrize('fallback', ['joint', 'none'])
@pytest.mark.parametrize('below', [0.062, 0.3])
def test_the_blind_screw_is_taken_only_when_it_keeps_the_safety_distance(
        geometries, below, fallback):
    # plan_motion runs the screw loop without dampers first and keeps its path when the
    # whole path keeps the safety distance. A box 6.2 cm below the halfway point lets the
    # blind path pass at 2.4 mm (the tests' model): joint space goes around it, or the
    # dampers steer around it without the joint-space fallback; 30 cm below, the blind path
    # is the plan. Bugs tried: the blind path checked for contact only (taken at 2.4 mm),
    # no blind loop first (the plan differs from it), and the detour before joint space
    # (a SCREW_DETOUR with the fallback on).
    chain = geometries['panda'].chain
    start = chain.forward_kinematics(PANDA_READY)
    goal = start.copy()
    goal[1, 3] += 0.4
    centre = start[:3, 3] + (0.0, 0.2, -below)
    avoidance = Avoidance(geometries['panda'].scene(box_scene(centre)), CollisionConfig())
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    obstacle = [box((0.1, 0.05, 0.1), centre)]
    blind = plan_to_pose(chain, PANDA_READY, goal)
    passes = min(arm.clearance(PANDA_JOINTS, q, obstacle) for q in densify(blind.path, 0.005))
    plan = plan_motion(chain, PANDA_READY, goal, PlannerConfig(fallback=fallback),
                       avoidance=avoidance)
    assert plan.result.success, plan.result.message
    kept = min(arm.clearance(PANDA_JOINTS, q, obstacle)
               for q in densify(plan.result.path, 0.005))
    if below < 0.1:
        assert 0.0 < passes < avoidance.config.safety_distance, passes
        around = Motion.JOINT if fallback == 'joint' else Motion.SCREW_DETOUR
        assert plan.motion is around and kept >= 0.005 - 1e-6, (plan.motion, kept)
    else:
        assert plan.motion is Motion.SCREW and np.array_equal(plan.result.path, blind.path)


def test_a_straight_screw_into_a_box_stops_there_and_joint_space_takes_over(geometries):
    # The blind screw runs through a box on its way to a goal 40 cm along y. plan_motion
    # asks the loop every few iterations whether its configuration keeps the planning
    # distance and stops it at the first that does not (such a path fails path_is_clear
    # anyway); the joint-space fallback plans as before. Bug tried: the loop never asked
    # (it ran the whole blind screw first, 3x the iterations).
    chain = geometries['panda'].chain
    start = chain.forward_kinematics(PANDA_READY)
    goal = start.copy()
    goal[1, 3] += 0.4
    avoidance = Avoidance(geometries['panda'].scene(box_scene(start[:3, 3] + (0.0, 0.2, 0.0))),
                          CollisionConfig())
    blind = plan_to_pose(chain, PANDA_READY, goal)
    assert blind.success and not path_is_clear(avoidance, blind.path)
    plan = plan_motion(chain, PANDA_READY, goal, avoidance=avoidance)
    assert plan.result.success and plan.motion is Motion.JOINT, plan.result.message
    stopped = plan.screw
    assert 'stopped there' in stopped.message and stopped.iterations < blind.iterations / 2
    assert np.array_equal(stopped.path, blind.path[:len(stopped.path)])  # the same loop
    assert avoidance.scene.clearance(stopped.path[-1]) < avoidance.keep
    asked = stopped.path[8:-1:8]  # the loop's earlier answers: clear
    assert all(avoidance.scene.clearance(q) >= avoidance.keep for q in asked)


def test_a_detour_that_gets_no_closer_stops_early(geometries):
    # A 60 cm wall between the tip and its goal: the dampers slide the arm along it but
    # not around it. The loop gives up once its closest approach (measured here by FK)
    # has not shrunk by 1 % for BEST_ERROR_ITERATIONS, so the fallback starts sooner.
    # Bug tried: no such check (the loop went on to the detour cap, 509 iterations and
    # 245 without getting 1 % closer).
    chain = geometries['panda'].chain
    start = chain.forward_kinematics(PANDA_READY)
    goal = start.copy()
    goal[1, 3] += 0.4
    wall = box_scene(start[:3, 3] + (0.0, 0.2, 0.0), size=(0.6, 0.02, 0.6))
    avoidance = Avoidance(geometries['panda'].scene(wall), CollisionConfig())
    result = plan_to_pose(chain, PANDA_READY, goal, avoidance=avoidance)
    assert not result.success and result.status is PlanStatus.STALLED, result.message
    best, best_at, longest_wait = np.inf, 0, 0
    for i, q in enumerate(result.path):
        tip = chain.forward_kinematics(q)
        cosine = (np.trace(goal[:3, :3].T @ tip[:3, :3]) - 1.0) / 2.0
        error = (np.linalg.norm(tip[:3, 3] - goal[:3, 3])
                 + PROGRESS_LENGTH * np.arccos(np.clip(cosine, -1.0, 1.0)))
        if error < (1.0 - PROGRESS_FRACTION) * best:
            best, best_at = error, i
        longest_wait = max(longest_wait, i - best_at)
    assert longest_wait <= BEST_ERROR_ITERATIONS + 1, longest_wait
    assert result.iterations < DETOUR_ITERATIONS / 2, result.iterations


def test_a_detour_is_shortcut_to_straight_joint_segments_that_keep_clear(geometries):
    # The dampers bend the screw around the box a step at a time; plan_motion then joins
    # the detour's points by the longest straight joint segments that keep the safety
    # distance. Bugs tried: no shortcut (99 segments, 1.96 rad of joint travel against
    # 1.66) and a shortcut that joins the last point unchecked (one segment, through the
    # box by the tests' model).
    chain = geometries['panda'].chain
    goal, avoidance, centre = shelf_on_the_way(geometries['panda'])
    plan = plan_motion(chain, PANDA_READY, goal, PlannerConfig(fallback='none'),
                       avoidance=avoidance)
    assert plan.motion is Motion.SCREW_DETOUR and 'shortcut' in plan.result.message
    path = plan.result.path
    detour = plan_to_pose(chain, PANDA_READY, goal, avoidance=avoidance).path
    assert np.allclose(path[[0, -1]], detour[[0, -1]])
    steps = np.diff(path, axis=0)
    directions = steps / np.linalg.norm(steps, axis=1, keepdims=True)
    bends = np.count_nonzero(np.einsum('ij,ij->i', directions[:-1], directions[1:]) < 1 - 1e-9)
    assert bends <= 4, bends
    assert np.abs(steps).max() <= MAX_JOINT_STEP + 1e-12
    travel = [np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in (path, detour)]
    assert travel[0] < 0.9 * travel[1], travel
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    obstacle = [box((0.1, 0.05, 0.1), centre)]
    assert min(arm.clearance(PANDA_JOINTS, q, obstacle)
               for q in densify(path, 0.002)) >= 0.005 - 1e-6
    assert np.allclose([p.position() for p in plan.result.poses],
                       [chain.forward_kinematics(q)[:3, 3] for q in path])


def test_collision_samples_keep_every_shape_within_a_centimetre(geometries):
    chain = geometries['panda'].chain
    goal = chain.forward_kinematics(PANDA_READY)
    goal[:3, 3] += (0.2, 0.2, -0.2)
    plan = plan_to_pose(chain, PANDA_READY, goal)
    timed = time_parametrize(plan.path, chain.velocity_limits, np.full(7, 5.0), None,
                             (chain.lower, chain.upper))
    times, samples, steps = collision_samples(
        timed.times, timed.positions, timed.velocities,
        geometries['panda'].scene(PlanningScene()).motion_rates)
    assert np.all(np.abs(np.diff(samples, axis=0)) <= steps + 1e-12)
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    previous = None
    for q in samples:
        placed = arm.placed(PANDA_JOINTS, q)
        corners = [pose @ np.array([x, y, z, 1.0]) for _, shape, pose in placed
                   for x, y, z in _extreme_points(shape)]
        if previous is not None:
            moved = max(np.linalg.norm(a[:3] - b[:3]) for a, b in zip(corners, previous))
            assert moved <= COLLISION_SAMPLE_MOTION + 1e-9
        previous = corners
    assert np.all(np.diff(times) > 0.0) and times[-1] == timed.times[-1]


def _extreme_points(shape):
    """Points on the surface of a shape that move farthest: its ends and rim."""
    import coal
    if isinstance(shape, coal.Capsule):
        h, r = shape.halfLength, shape.radius
        return [(sx * r, sy * r, sz * (h + r)) for sx in (-1, 0, 1) for sy in (-1, 0, 1)
                for sz in (-1, 1)]
    if isinstance(shape, coal.Box):
        x, y, z = shape.halfSide
        return [(a * x, b * y, c * z) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
    return [(0.0, 0.0, 0.0)]


def test_a_start_in_collision_is_refused(geometries):
    chain = geometries['panda'].chain
    tcp = chain.forward_kinematics(PANDA_READY)[:3, 3]
    avoidance = Avoidance(geometries['panda'].scene(box_scene(tcp)), CollisionConfig())
    with pytest.raises(StartStateInCollisionError, match="'shelf'"):
        plan_to_pose(chain, PANDA_READY, chain.forward_kinematics(PANDA_READY),
                     avoidance=avoidance)


def test_a_start_between_the_safety_and_the_planning_distance_still_plans(geometries):
    # A wide table under the hand at READY, raised until the tests' own model puts the
    # robot 5.2 mm above it: closer than the planning distance (5.5 mm), not than the
    # safety distance. A goal 15 cm along the table keeps about that height: the plan must
    # run at the start's own clearance, and keep the safety distance along the way; at
    # 4.8 mm the start is in collision. Bug tried: at_start ignoring the start's clearance
    # (the planners keep 5.5 mm: every IK solution of the goal, at the start's height,
    # "collides", GOAL_IN_COLLISION).
    chain = geometries['panda'].chain
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    tcp = chain.forward_kinematics(PANDA_READY)[:3, 3]
    size = (0.6, 0.6, 0.02)
    base = ('panda_link0',)  # the planner leaves the base to the world

    def clearance(q, centre):
        return arm.clearance(PANDA_JOINTS, q, [box(size, centre)], exclude=base)

    for height, planned in ((0.0052, True), (0.0048, False)):
        centre = tcp + (0.2, 0.0, -0.2)  # clear of the shoulder, under the hand
        for _ in range(4):  # the hand's lowest point is where the table's top must be
            centre[2] += clearance(PANDA_READY, centre) - height
        assert clearance(PANDA_READY, centre) == pytest.approx(height, abs=2e-5)
        avoidance = Avoidance(geometries['panda'].scene(box_scene(centre, size)),
                              CollisionConfig())
        goal = chain.forward_kinematics(PANDA_READY)
        goal[1, 3] += 0.15
        if not planned:
            with pytest.raises(StartStateInCollisionError, match="'shelf'"):
                plan_motion(chain, PANDA_READY, goal, avoidance=avoidance)
            continue
        assert avoidance.at_start(PANDA_READY).keep == pytest.approx(height, abs=2e-5)
        plan = plan_motion(chain, PANDA_READY, goal, avoidance=avoidance)
        assert plan.result.success, plan.result.message
        assert min(clearance(q, centre) for q in densify(plan.result.path, 0.002)) >= 0.005 - 1e-6


def test_ik_keeps_searching_past_colliding_solutions(geometries):
    chain = geometries['panda'].chain
    target = chain.forward_kinematics(PANDA_READY)
    target[:3, 3] += (0.15, 0.0, -0.1)
    # a post where the seed's solution has its elbow
    elbow = chain.link_pose('panda_link4', dict(zip(PANDA_JOINTS, PANDA_READY)))[:3, 3]
    scene = geometries['panda'].scene(box_scene(elbow, (0.1, 0.1, 0.1)))
    avoidance = Avoidance(scene, CollisionConfig())
    blind = solve_ik(chain, target, PANDA_READY, timeout=0.2)
    assert blind.success
    result = solve_ik(chain, target, PANDA_READY, timeout=0.2, avoidance=avoidance)
    assert result.success, result.message
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    assert arm.clearance(PANDA_JOINTS, result.q, [box((0.1, 0.1, 0.1), elbow)]) >= 0.005 - 1e-6


def test_a_cartesian_line_through_a_box_stops_before_it(geometries):
    chain = geometries['panda'].chain
    goal, avoidance, centre = shelf_on_the_way(geometries['panda'])
    result = plan_cartesian_path(chain, PANDA_READY, [goal], avoidance=avoidance)
    assert 0.05 < result.fraction < 0.5, result.message  # the wide hand meets it early
    assert 'collision ahead: ' in result.message and "'shelf'" in result.message
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    obstacle = [box((0.1, 0.05, 0.1), centre)]
    assert min(arm.clearance(PANDA_JOINTS, q, obstacle) for q in result.plan.path) > 0.0


def test_an_attached_part_raises_the_motion_rates_by_its_reach(geometries):
    """The contract's sampling must keep a long part in the hand within 1 cm, too."""
    bar = SceneObject('bar', Pose((0.0, 0.0, 0.3)), (Primitive('box', (0.02, 0.02, 0.6)),),
                      attach_link='panda_hand', touch_links=('panda_hand',))
    free = geometries['panda'].scene(PlanningScene()).motion_rates
    held = geometries['panda'].scene(PlanningScene((bar,))).motion_rates
    assert np.all(held >= free)
    # the bar's far end is 0.6 m beyond the hand, which is 0.107 m past joint 7's origin
    assert held[-1] >= free[-1] + 0.4


RAIL_URDF = """<robot name="rail">
  <link name="base"/>
  <link name="turret"/>
  <link name="carriage">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="arm">
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.2 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="swing" type="revolute"><parent link="base"/><child link="turret"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="rail" type="prismatic"><parent link="turret"/><child link="carriage"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1.0" velocity="1" effort="1"/></joint>
  <joint name="wrist" type="revolute"><parent link="carriage"/><child link="arm"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
</robot>"""


def test_motion_rates_bound_every_point_on_a_chain_with_a_prismatic_joint(tmp_path):
    # The rates bound how far any point of any body moves per unit of each joint (the
    # contract's 1 cm sampling and conservative advancement rely on it). They ignored
    # the travel of a prismatic joint between a revolute joint and the body: on this rail,
    # 'swing' moves the arm's far corner 1.45 m per radian with the carriage out, and the
    # rate said 0.46 (now 1.46). Judged by yourdfpy's FK of the URDF's own boxes, by
    # finite differences. Bug tried: the travel left out fails the test (0.46 < 1.45).
    path = tmp_path / 'rail.urdf'
    path.write_text(RAIL_URDF)
    chain = load_chain(path, 'base', 'arm')
    rates = RobotGeometry(chain, CollisionConfig(self_collision=False)).scene(
        PlanningScene()).motion_rates
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    corners = {'carriage': _box_corners((0.1, 0.1, 0.1), (0.0, 0.0, 0.0)),
               'arm': _box_corners((0.2, 0.05, 0.05), (0.2, 0.0, 0.0))}

    def points(q):
        robot.update_cfg(dict(zip(chain.joint_names, q)))
        return np.vstack([(robot.get_transform(link, 'base') @ c.T).T[:, :3]
                          for link, c in corners.items()])

    rng = np.random.default_rng(5)
    worst = np.zeros(chain.dof)
    for _ in range(200):
        q = chain.random_configuration(rng)
        q[1] = rng.choice([chain.lower[1], chain.upper[1], q[1]])
        for j in range(chain.dof):
            step = np.zeros(chain.dof)
            step[j] = 1e-6
            moved = np.linalg.norm(points(q + step) - points(q), axis=1).max() / 1e-6
            worst[j] = max(worst[j], moved)
    assert worst[0] > 1.3  # the carriage out: the far corner is 1.45 m from the axis
    assert np.all(worst <= rates + 1e-6), (worst, rates)


def _box_corners(size, centre):
    """The 8 corners of a box (homogeneous rows) in its link's frame."""
    half = np.array(size) / 2
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return np.hstack([np.array(centre) + signs * half, np.ones((8, 1))])


SLIDE_URDF = """<robot name="slide">
  <link name="base"/>
  <link name="carriage">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1" velocity="1" effort="1"/></joint>
</robot>"""


def carriage_and_wall(tmp_path, count):
    """Return (the slide's scene with the wall, ``count`` samples 1 cm apart, clearances).

    The clearances by hand: the carriage's face to the wall's, 0.7 m - q, until it is in.
    """
    path = tmp_path / 'slide.urdf'
    path.write_text(SLIDE_URDF)
    chain = load_chain(path, 'base', 'carriage')
    wall = SceneObject('wall', Pose((0.8, 0.0, 0.0)), (Primitive('box', (0.1, 0.1, 0.1)),))
    scene = RobotGeometry(chain, CollisionConfig(self_collision=False)).scene(
        PlanningScene((wall,)))
    samples = (0.0037 + 0.01 * np.arange(count))[:, None]
    return scene, samples, (0.8 - 0.05) - (samples[:, 0] + 0.05)


def test_conservative_advancement_lands_on_the_first_contact_at_the_worst_closing_speed(
        tmp_path):
    # A carriage slides face-on towards a box: the clearance, 0.7 m - q, closes exactly as
    # fast as the motion rates allow, so every skip of conservative advancement is as long
    # as it may be, and the first sample in contact is the one it must land on. Random
    # segments (the tests above) leave slack: a closing speed underestimated 2x passes
    # them. Bugs tried: the closing speed halved (answers None, the contact skipped) and
    # 'i += 2 + ...' (answers sample 71; that one the random tests catch too).
    scene, samples, clearance = carriage_and_wall(tmp_path, 100)
    for within in (0.0, 0.02):
        expected = int(np.flatnonzero(clearance < within)[0])
        got = scene.first_contact(samples, np.array([0.01]), within)
        assert got is not None and got[0] == expected, (within, got, expected)
        assert scene.clearance(samples[expected]) == pytest.approx(clearance[expected],
                                                                   abs=1e-9)


def test_the_kernel_skips_a_pair_along_a_path_no_farther_than_its_worst_closing_speed(
        tmp_path):
    # The kernel's own conservative advancement (below_path, by the bounding spheres'
    # margin), on the carriage closing in on the wall as fast as its rates allow: every
    # sample whose clearance (by hand) is under the cap must be flagged, the path checked
    # in one call and in pieces of 16 with the skips carried over. Bugs tried: the skip
    # with the closing speed halved, and the carried count not reduced by the piece's
    # length (either: samples 70-79, in contact, unflagged).
    scene, samples, clearance = carriage_and_wall(tmp_path, 80)  # up to halfway in
    closing = scene._pair_rates @ np.array([0.01])
    for cap in (0.0, 0.02, 0.1):
        due = np.zeros(scene.pair_count, dtype=np.intc)
        whole = scene.kernel.below_path(samples, closing, cap, due)[:, 0]
        due = np.zeros(scene.pair_count, dtype=np.intc)
        pieces = np.concatenate([scene.kernel.below_path(samples[i:i + 16], closing, cap,
                                                         due)[:, 0]
                                 for i in range(0, len(samples), 16)])
        for flags in (whole, pieces):
            assert np.all(flags[clearance < cap]), (cap, np.flatnonzero(
                ~flags & (clearance < cap)))


def test_a_ball_inside_a_link_mesh_is_a_penetration(geometries):
    # Bug tried: meshes queried as their triangles (convex_hull_vertices returning None):
    # coal's distance between a mesh and a ball within it is the gap to its surface, so the
    # ball buried in the forearm reads as clear.
    robot = geometries['panda']
    forearm = robot.names.index('panda_link5')
    shape = robot.geometry.geometryObjects[forearm].geometry
    corners = shape.points() if isinstance(shape, coal.ConvexBase) else shape.vertices()
    for q in (PANDA_READY, np.array([0.4, -0.2, 0.3, -2.2, 0.5, 1.6, -0.3])):
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.chain.pinocchio_configuration(q))
        obj = robot.geometry.geometryObjects[forearm]
        middle = np.asarray(corners).mean(axis=0)  # inside the mesh: it is convex
        inside = (data.oMi[obj.parentJoint] * obj.placement).act(middle)
        at = (robot.chain.base_from_world @ np.append(inside, 1.0))[:3]
        ball = PlanningScene((SceneObject('ball', Pose(tuple(float(v) for v in at)),
                                          (Primitive('sphere', (0.01,)),)),))
        contact = robot.scene(ball).closest(q, 0.0)
        assert contact is not None and contact.clearance < -0.01, contact


def test_is_clear_answers_as_closest_does(geometries):
    # Bug tried: is_clear trusting the bounds (no exact query): it refuses 16 (at 0 mm) and
    # 39 (at 5 mm) of the 400 configurations that closest clears here.
    rng = np.random.default_rng(8)
    robot = geometries['panda']
    boxes = PlanningScene(tuple(
        SceneObject(f'b{i}', Pose(tuple(rng.uniform((-0.6, -0.6, 0.0), (0.6, 0.6, 0.9)))),
                    (Primitive('box', tuple(rng.uniform(0.05, 0.4, 3))),))
        for i in range(6)))
    scene = robot.scene(boxes)
    answers = set()
    for q in robot.chain.random_configuration(rng, 400):
        for within in (0.0, 0.005, 0.05):
            clear = scene.is_clear(q, within)
            assert clear == (scene.closest(q, within) is None)
            answers.add(clear)
    assert answers == {True, False}


def test_the_shipped_panda_is_franka_descriptions_meshes():
    # Bug tried: link5.stl scaled by 0.98 (trimesh) in urdf/meshes/panda: the bytes differ.
    root = etree.parse(str(URDF_DIR / 'panda.urdf')).getroot()
    named = {m.get('filename').rsplit('/', 1)[1]
             for m in root.iterfind('link/collision/geometry/mesh')}
    shipped = {path.name for path in (URDF_DIR / 'meshes/panda').glob('*.stl')}
    assert named == shipped == {f'link{i}.stl' for i in range(8)} | {'hand.stl'}
    franka = ERD / 'robots/panda_description/meshes/collision'
    for name in shipped:
        assert (URDF_DIR / 'meshes/panda' / name).read_bytes() == (franka / name).read_bytes()

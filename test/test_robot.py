# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""RobotChain: kinematics against yourdfpy and DH tables, limits, and typed URDF errors."""

import threading

from conftest import ARMS, ERD
from dq_planner import load_chain
from dq_planner.errors import (InvalidInputError, JointLimitError, NoChainError, UnknownLinkError,
                               UnsupportedJointError, UrdfError)
from dq_planner.robot import SharedChain
import numpy as np
import pinocchio as pin
import pytest
import yourdfpy


def yourdfpy_pose(urdf_path, joint_names, q, base, tip):
    """The tip pose in the base frame as yourdfpy computes it (an independent FK)."""
    robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False,
                               build_collision_scene_graph=False)
    cfg = dict(zip(joint_names, q))
    robot.update_cfg({name: cfg.get(name, 0.0) for name in robot.actuated_joint_names})
    return np.array(robot.get_transform(tip, base))


@pytest.mark.parametrize('arm', list(ARMS))
def test_forward_kinematics_equals_yourdfpy(chains, arm):
    chain = chains[arm]
    path, base, tip = ARMS[arm]
    rng = np.random.default_rng(21)
    for _ in range(5):
        q = chain.random_configuration(rng)
        assert np.allclose(chain.forward_kinematics(q),
                           yourdfpy_pose(path, chain.joint_names, q, base, tip), atol=1e-10)


def standard_dh(q, a, d, alpha):
    pose = np.eye(4)
    for theta, ai, di, al in zip(q, a, d, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(al), np.sin(al)
        pose = pose @ np.array([[ct, -st * ca, st * sa, ai * ct], [st, ct * ca, -ct * sa, ai * st],
                                [0, sa, ca, di], [0, 0, 0, 1]])
    return pose


def modified_dh(q, a, d, alpha):
    pose = np.eye(4)
    for theta, ai, di, al in zip(q, a, d, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(al), np.sin(al)
        pose = pose @ np.array([[ct, -st, 0, ai], [st * ca, ct * ca, -sa, -di * sa],
                                [st * sa, ct * sa, ca, di * ca], [0, 0, 0, 1]])
    return pose


def test_shipped_ur5e_matches_universal_robots_dh_table(chains):
    chain = chains['ur5e']
    rng = np.random.default_rng(22)
    for _ in range(10):
        q = chain.random_configuration(rng)
        expected = standard_dh(q, [0, -0.425, -0.3922, 0, 0, 0],
                               [0.1625, 0, 0, 0.1333, 0.0997, 0.0996],
                               [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0])
        assert np.allclose(chain.forward_kinematics(q), expected, atol=1e-12)


def test_shipped_panda_matches_franka_dh_table():
    chain = load_chain(ARMS['panda'][0], 'panda_link0', 'panda_link8')
    rng = np.random.default_rng(23)
    for _ in range(10):
        q = chain.random_configuration(rng)
        joints = modified_dh(q, [0, 0, 0, 0.0825, -0.0825, 0, 0.088],
                             [0.333, 0, 0.316, 0, 0.384, 0, 0],
                             [0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2,
                              np.pi / 2])
        expected = joints @ modified_dh([0.0], [0], [0.107], [0])
        assert np.allclose(chain.forward_kinematics(q), expected, atol=1e-12)


def test_limits_and_names_come_from_the_urdf(panda, chains):
    assert panda.joint_names == tuple(f'panda_joint{i}' for i in range(1, 8))
    assert np.allclose(panda.lower,
                       [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    assert np.allclose(panda.upper, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    assert np.allclose(panda.velocity_limits, [2.175] * 4 + [2.61] * 3)
    assert chains['ur5e'].dof == 6


def test_xml_text_and_file_path_give_the_same_chain(panda):
    text = ARMS['panda'][0].read_text()
    from_text = load_chain(text, 'panda_link0', 'panda_hand_tcp')
    q = panda.center
    assert np.allclose(from_text.forward_kinematics(q), panda.forward_kinematics(q))


def test_base_link_that_is_not_the_root(chains):
    path = ARMS['erd_panda'][0]
    chain = load_chain(path, 'panda_link2', 'panda_link8')
    assert chain.joint_names[0] == 'panda_joint3'
    rng = np.random.default_rng(24)
    q = chain.random_configuration(rng)
    assert np.allclose(chain.forward_kinematics(q),
                       yourdfpy_pose(path, chain.joint_names, q, 'panda_link2', 'panda_link8'),
                       atol=1e-10)
    _, _, jacobian = chain.pose_and_jacobian(q)
    dq = np.zeros(chain.dof)
    dq[2] = 1e-7
    m0, m1 = chain.tip_placement(q), chain.tip_placement(q + dq)
    assert np.allclose(jacobian[:3, 2], (m1.translation - m0.translation) / 1e-7, atol=1e-6)


MIXED = """<robot name="mixed">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tip"/>
  <link name="side"/>
  <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit velocity="3" effort="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0" rpy="0 1.5707963 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.1" upper="0.3" velocity="0.5" effort="1"/></joint>
  <joint name="bend" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.05 0.1" rpy="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="2" effort="1"/></joint>
  <joint name="tool" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0 0 0.15" rpy="0.1 0.2 0.3"/></joint>
  <joint name="side_joint" type="revolute"><parent link="l1"/><child link="side"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/>
    <mimic joint="spin"/></joint>
</robot>"""


def test_continuous_prismatic_and_fixed_tip(tmp_path):
    chain = load_chain(MIXED, 'base', 'tip')
    assert chain.joint_names == ('spin', 'slide', 'bend')
    assert chain.lower[0] == -np.inf and chain.upper[0] == np.inf
    path = tmp_path / 'mixed.urdf'
    path.write_text(MIXED)
    rng = np.random.default_rng(25)
    for _ in range(5):
        q = chain.random_configuration(rng)
        q[0] += 4.0  # beyond pi: a continuous joint has no limit
        chain.check_configuration(q)
        assert np.allclose(chain.forward_kinematics(q),
                           yourdfpy_pose(path, chain.joint_names, q, 'base', 'tip'), atol=1e-10)
        # Pinocchio's own integration of the (cos, sin) joint agrees with our coordinates.
        model = chain._model
        step = np.array([0.3, 0.01, -0.02])
        assert np.allclose(pin.integrate(model, chain.pinocchio_configuration(q), step),
                           chain.pinocchio_configuration(q + step), atol=1e-12)


def test_mimic_joint_inside_the_chain_is_refused():
    with pytest.raises(UnsupportedJointError, match='mimic'):
        load_chain(MIXED, 'base', 'side')


@pytest.mark.parametrize('urdf, base, tip, error, text', [
    ('/nonexistent/robot.urdf', 'a', 'b', UrdfError, 'not found'),
    ('<robot name="x"><link name="a"></robot>', 'a', 'b', UrdfError, 'cannot parse'),
    ('   ', 'a', 'b', UrdfError, 'not found'),
    (MIXED, 'base', 'nowhere', UnknownLinkError, "tip_link 'nowhere'"),
    (MIXED, 'nowhere', 'tip', UnknownLinkError, "base_link 'nowhere'"),
    (MIXED, 'tip', 'base', NoChainError, 'not an ancestor'),
    (MIXED, 'side', 'tip', NoChainError, 'no kinematic chain'),
    (MIXED, 'l3', 'tip', UrdfError, 'no movable joint'),
])
def test_bad_urdf_input_raises_a_typed_error(urdf, base, tip, error, text):
    with pytest.raises(error, match=text):
        load_chain(urdf, base, tip)


def test_empty_xml_text_is_refused():
    with pytest.raises(UrdfError, match='cannot parse|no links'):
        load_chain('<robot name="empty"/>', 'a', 'b')


def test_check_configuration(panda):
    with pytest.raises(InvalidInputError, match='expected 7'):
        panda.check_configuration(np.zeros(6))
    q = panda.center.copy()
    q[2] = np.nan
    with pytest.raises(InvalidInputError, match='panda_joint3 is not a finite'):
        panda.check_configuration(q)
    q = panda.center.copy()
    q[3] = 0.5
    with pytest.raises(JointLimitError, match='panda_joint4') as caught:
        panda.check_configuration(q)
    assert caught.value.upper == pytest.approx(-0.0698)
    q[3] = -0.0698 + 1e-4
    assert panda.check_configuration(q, tolerance=1e-3)[3] == pytest.approx(-0.0698)


def test_link_pose_uses_the_given_joint_positions(panda):
    q = panda.center
    positions = dict(zip(panda.joint_names, q))
    assert np.allclose(panda.link_pose('panda_hand_tcp', positions), panda.forward_kinematics(q))
    assert np.allclose(panda.link_pose('panda_link0', positions), np.eye(4))
    with pytest.raises(InvalidInputError, match='frame_id'):
        panda.link_pose('no_such_link', positions)


def test_shipped_ur5e_limits_are_universal_robots_own(chains):
    # Universal_Robots_ROS2_Description, config/ur5e/joint_limits.yaml: the elbow +-pi (a
    # controller loaded with it rejects 4.27 rad, which the old +-2 pi let IK answer).
    chain = chains['ur5e']
    elbow = chain.joint_names.index('elbow_joint')
    assert chain.lower[elbow] == -np.pi and chain.upper[elbow] == np.pi
    others = [i for i in range(chain.dof) if i != elbow]
    assert np.all(chain.lower[others] == -2 * np.pi) and np.all(chain.upper[others] == 2 * np.pi)
    assert np.allclose(chain.velocity_limits, np.pi)


def test_whole_turns_keep_the_pose_and_stay_in_the_limits(chains):
    ur5e, panda = chains['ur5e'], chains['panda']
    rng = np.random.default_rng(41)
    turnable = (ur5e.upper - ur5e.lower) >= 2 * np.pi
    assert turnable.all()  # +-360 deg, the elbow +-180 deg: a whole turn at its ends
    for _ in range(50):
        q, reference = ur5e.random_configuration(rng, 2)
        turned = ur5e.turned_towards(q, reference)
        assert np.allclose(ur5e.forward_kinematics(turned), ur5e.forward_kinematics(q),
                           atol=1e-12)
        assert np.all(turned >= ur5e.lower) and np.all(turned <= ur5e.upper)
        turns = (turned - q) / (2 * np.pi)
        assert np.allclose(turns, np.round(turns))
        # no other whole turn within the limits is nearer the reference
        for k in (-2, -1, 1, 2):
            other = turned + 2 * np.pi * k
            inside = (other >= ur5e.lower) & (other <= ur5e.upper) & turnable
            assert np.all(np.abs(other - reference)[inside]
                          >= np.abs(turned - reference)[inside] - 1e-12)
    q = panda.random_configuration(rng)  # no Panda joint spans a whole turn
    assert np.array_equal(panda.turned_towards(q, panda.center), q)


# A joint and a link share a name, as in the Unitree Z1's gripperStator.
CLASH = """<robot name="clash">
  <link name="base"/><link name="arm"/><link name="grip"/>
  <joint name="lift" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="grip" type="fixed"><parent link="arm"/><child link="grip"/>
    <origin xyz="0.2 0 0.1" rpy="0 0.5 0"/></joint>
</robot>"""


def test_a_link_name_means_the_link_also_where_a_joint_has_that_name(tmp_path):
    path = tmp_path / 'clash.urdf'
    path.write_text(CLASH)
    chain = load_chain(CLASH, 'base', 'grip')
    for q in (np.array([0.0]), np.array([1.3])):
        assert np.allclose(chain.forward_kinematics(q),
                           yourdfpy_pose(path, ('lift',), q, 'base', 'grip'), atol=1e-12)
        assert np.allclose(chain.link_pose('grip', {'lift': q[0]}),
                           yourdfpy_pose(path, ('lift',), q, 'base', 'grip'), atol=1e-12)


def test_the_unitree_z1_chain_to_its_gripper_stator():
    urdf = ERD / 'robots/z1_description/urdf/z1.urdf'
    chain = load_chain(urdf, 'link00', 'gripperStator')
    rng = np.random.default_rng(3)
    for q in chain.random_configuration(rng, 5):
        assert np.allclose(chain.forward_kinematics(q),
                           yourdfpy_pose(urdf, chain.joint_names, q, 'link00', 'gripperStator'),
                           atol=1e-10)


def test_frames_a_client_may_name_are_links_only(panda):
    assert panda.has_link('panda_link3') and panda.has_link('panda_hand_tcp')
    for name in ('panda_joint3', 'universe', 'panda_hand_tcp_joint', 'nothing'):
        assert not panda.has_link(name)
        with pytest.raises(InvalidInputError, match='frame_id'):
            panda.link_pose(name, {})


def test_the_joints_a_link_pose_depends_on(chains):
    panda = chains['erd_panda']  # with fingers, outside the chain
    assert panda.joints_to_link('panda_link0') == ()
    assert panda.joints_to_link('panda_link3') == ('panda_joint1', 'panda_joint2',
                                                   'panda_joint3')
    assert panda.joints_to_link('panda_leftfinger') == tuple(
        f'panda_joint{i}' for i in range(1, 8)) + ('panda_finger_joint1',)


def test_equivalent_configurations_keep_the_pose_within_the_limits(chains):
    chain = chains['ur5e']
    rng = np.random.default_rng(8)
    q = chain.random_configuration(rng)
    reference = chain.random_configuration(rng)
    turns = chain.equivalent_configurations(q, reference, count=40)
    path, base, tip = ARMS['ur5e']
    expected = yourdfpy_pose(path, chain.joint_names, q, base, tip)
    distances = np.linalg.norm(turns - reference, axis=1)
    # two values in +-2 pi for each of five joints; the elbow (+-pi) has only its own
    assert len(turns) == 32 and np.all(np.diff(distances) >= 0.0)
    assert np.all(turns[:, chain.joint_names.index('elbow_joint')] == q[2])
    for other in turns[:5]:
        assert np.all((other >= chain.lower) & (other <= chain.upper))
        assert np.allclose(np.remainder(other - q + np.pi, 2 * np.pi), np.pi)
        assert np.allclose(yourdfpy_pose(path, chain.joint_names, other, base, tip), expected,
                           atol=1e-9)
    # the Panda has no joint of range 2 pi: q is its only configuration
    panda = chains['panda']
    assert np.array_equal(panda.equivalent_configurations(panda.center, panda.center),
                          panda.center[None])


def test_a_shared_chain_gives_every_thread_its_own_answers(chains):
    """8 threads call one chain at once; each gets the answers of its own configuration.

    Without the lock (the chain itself shared) some answers are another thread's: 40 of
    48 000 here, Pinocchio's Data being scratch that every call writes.
    """
    chain = SharedChain(chains['panda'])
    rng = np.random.default_rng(0)
    configurations = [chain.random_configuration(rng) for _ in range(8)]
    names = chain.joint_names
    expected = [(chain.forward_kinematics(q), chain.link_pose('panda_link5', dict(zip(names, q))))
                for q in configurations]
    wrong = []

    def work(i: int) -> None:
        q, named = configurations[i], dict(zip(names, configurations[i]))
        for _ in range(3000):
            if not (np.array_equal(chain.forward_kinematics(q), expected[i][0])
                    and np.array_equal(chain.link_pose('panda_link5', named), expected[i][1])):
                wrong.append(i)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert wrong == []

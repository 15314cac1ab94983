# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""dq_planner_srdf: the SRDF it writes is read by the node and agrees with the tests' model.

Pairs it disables as ``Never`` are judged by :mod:`scene_geometry` (coal shapes from the
URDF placed by yourdfpy) at configurations of the test's own drawing.
"""

from conftest import ARMS, ERD, URDF_DIR
from dq_planner.collision import disabled_pairs_of_srdf
from dq_planner.srdf_tool import main
from lxml import etree
import numpy as np
from scene_geometry import ArmGeometry
import yourdfpy


PANDA_JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
# Elbow folded shut: the hand meets the upper arm (test_collision's folded pose).
FOLDED = np.array([0.0, 0.3, 0.0, -3.0, 0.0, 0.3, 0.0])


def run(tmp_path, *args):
    out = tmp_path / 'robot.srdf'
    code = main([*map(str, args), '--output', str(out)])
    return code, out


def test_the_srdf_is_read_by_the_node_and_never_disables_a_pair_that_collides(tmp_path):
    # Bug tried: every sampled pair written as 'Never' (the hits ignored): the folded
    # elbow's pair is disabled and this fails. With 1000 samples the fingers against link3
    # (in collision at the folded elbow) were never hit: the default 10 000 are needed.
    code, out = run(tmp_path, URDF_DIR / 'panda.urdf', 'panda_link0', 'panda_hand_tcp')
    assert code == 0
    root = etree.parse(str(out)).getroot()
    reasons = {frozenset((e.get('link1'), e.get('link2'))): e.get('reason')
               for e in root.iterfind('disable_collisions')}
    assert disabled_pairs_of_srdf(out.read_text()) == set(reasons)  # the node's reader
    assert reasons[frozenset(('panda_link1', 'panda_link2'))] == 'Adjacent'
    assert set(reasons.values()) <= {'Adjacent', 'Default', 'Always', 'Never'}
    arm = ArmGeometry(URDF_DIR / 'panda.urdf', 'panda_link0')
    links = sorted({link for link, _, _ in arm.shapes})
    colliding = {frozenset((a, b)) for i, a in enumerate(links) for b in links[i + 1:]
                 if arm.self_clearance(PANDA_JOINTS, FOLDED, [(a, b)]) < 0.0}
    assert colliding and not any(reasons.get(p) == 'Never' for p in colliding), colliding
    never = [tuple(p) for p, r in reasons.items() if r == 'Never']
    robot = yourdfpy.URDF.load(str(URDF_DIR / 'panda.urdf'), load_meshes=False,
                               build_collision_scene_graph=False)
    lower = np.array([robot.joint_map[j].limit.lower for j in PANDA_JOINTS])
    upper = np.array([robot.joint_map[j].limit.upper for j in PANDA_JOINTS])
    for q in np.random.default_rng(99).uniform(lower, upper, (150, 7)):
        for a, b in never:
            assert arm.self_clearance(PANDA_JOINTS, q, [(a, b), (b, a)]) > 0.0, (a, b, q)


def test_a_mesh_robot_gets_its_srdf_and_bad_input_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv('ROS_PACKAGE_PATH', str(ERD))  # its package:// meshes, as for the node
    urdf, base, tip = ARMS['erd_ur5']
    code, out = run(tmp_path, urdf, base, tip, '--samples', 100)
    assert code == 0 and disabled_pairs_of_srdf(out.read_text())
    assert 'pairs disabled' in capsys.readouterr().err
    code, _ = run(tmp_path, tmp_path / 'missing.urdf', base, tip)
    err = capsys.readouterr().err
    assert code == 1 and 'missing.urdf' in err and 'Traceback' not in err

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""How far the real Panda sticks out of the shipped collision bodies.

example-robot-data's collision meshes of the Panda (the same kinematics as
urdf/panda.urdf), placed by yourdfpy's FK of their own URDF, against the union of the
shipped capsules and box placed by yourdfpy's FK of urdf/panda.urdf, over random
configurations within the limits. Two measures per link: its mesh's vertices, and its
surface (the triangles split until no edge is longer than 5 mm). Positive: outside.
Usage: python bench/containment.py [--configurations N]
"""

from __future__ import annotations

import argparse

from common import ERD, ROOT, write_table
from lxml import etree
import numpy as np
from scipy.spatial.transform import Rotation
import trimesh
import yourdfpy


JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
LINKS = [f'panda_link{i}' for i in range(8)] + ['panda_hand']
PANDA = ERD / 'panda_description'


def shipped_bodies() -> list[tuple[str, str, np.ndarray, tuple[float, ...]]]:
    """Return (link, 'cylinder' (a capsule) or 'box', origin, dimensions) of the shipped URDF."""
    bodies = []
    for link in etree.parse(str(ROOT / 'urdf/panda.urdf')).getroot().iterfind('link'):
        for collision in link.iterfind('collision'):
            origin, shape = collision.find('origin'), collision.find('geometry')[0]
            pose = np.eye(4)
            pose[:3, :3] = Rotation.from_euler(
                'xyz', [float(v) for v in origin.get('rpy').split()]).as_matrix()
            pose[:3, 3] = [float(v) for v in origin.get('xyz').split()]
            dims = ((float(shape.get('length')), float(shape.get('radius')))
                    if shape.tag == 'cylinder'
                    else tuple(float(v) for v in shape.get('size').split()))
            bodies.append((link.get('name'), shape.tag, pose, dims))
    return bodies


def outside(points: np.ndarray, kind: str, pose: np.ndarray, dims) -> np.ndarray:
    """Return the signed distance [m] of points to a placed capsule or box."""
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    if kind == 'cylinder':
        axial = np.clip(local[:, 2], -dims[0] / 2, dims[0] / 2)
        return np.linalg.norm(local - np.outer(axial, [0.0, 0.0, 1.0]), axis=1) - dims[1]
    excess = np.abs(local) - np.array(dims) / 2
    return np.linalg.norm(np.maximum(excess, 0.0), axis=1) + np.minimum(excess.max(axis=1), 0)


def main() -> None:
    """Measure every link; write bench/results/containment.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--configurations', type=int, default=100)
    args = parser.parse_args()
    real = yourdfpy.URDF.load(str(PANDA / 'urdf/panda.urdf'), load_meshes=False,
                              build_collision_scene_graph=False)
    shipped = yourdfpy.URDF.load(str(ROOT / 'urdf/panda.urdf'), load_meshes=False,
                                 build_collision_scene_graph=False)
    points = {}
    for name in LINKS:
        [collision] = real.link_map[name].collisions
        mesh = trimesh.load(str(PANDA / collision.geometry.mesh.filename.split(
            'panda_description/')[1]))
        surface, _ = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, 0.005)
        points[name] = (np.asarray(mesh.vertices), np.asarray(surface))
    bodies = shipped_bodies()
    lower = np.array([real.joint_map[j].limit.lower for j in JOINTS])
    upper = np.array([real.joint_map[j].limit.upper for j in JOINTS])
    worst = {name: [-np.inf, -np.inf] for name in LINKS}
    for q in np.random.default_rng(0).uniform(lower, upper, (args.configurations, 7)):
        cfg = dict(zip(JOINTS, q))
        real.update_cfg({j: cfg.get(j, 0.0) for j in real.actuated_joint_names})
        shipped.update_cfg(cfg)
        placed = [(kind, np.array(shipped.get_transform(link, 'panda_link0')) @ pose, dims)
                  for link, kind, pose, dims in bodies]
        for name, sets in points.items():
            world = np.array(real.get_transform(name, 'panda_link0'))
            for k, local in enumerate(sets):
                at = local @ world[:3, :3].T + world[:3, 3]
                gap = np.min([outside(at, *body) for body in placed], axis=0)
                worst[name][k] = max(worst[name][k], float(gap.max()))
    rows = [[name, 1e3 * w[0], 1e3 * w[1]] for name, w in worst.items()]
    write_table('containment', 'The shipped Panda bodies against the real collision meshes',
                ['link', 'vertices outside [mm]', 'surface outside [mm]'], rows,
                f'{args.configurations} random configurations within the limits (seed 0); '
                'the largest distance of a mesh point outside the union of all shipped '
                "bodies, placed there. Meshes: example-robot-data's collision meshes of the "
                'Panda. panda_link0 never moves and is not checked against the scene.')


if __name__ == '__main__':
    main()

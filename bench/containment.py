# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Does the geometry the node plans with contain the robot's collision meshes?

For every mesh body of the shipped Panda and of example-robot-data's mesh arms, in the
body's own frame (containment does not depend on the configuration): the mesh as trimesh
reads it from the file the URDF names, its surface split until no edge is longer than
2 mm; the shape coal is asked for exact distances (the mesh's convex hull when the mesh is
convex, else its triangles); and the kernel's spheres. Positive distances are outside.
The shipped Panda's mesh files are compared byte for byte with example-robot-data's copy
of franka_description's collision meshes.
Usage: python bench/containment.py
"""

from __future__ import annotations

from pathlib import Path

import coal
from collision_kernel import ROBOTS
from common import ERD, write_table
from dq_planner.collision import RobotGeometry
import numpy as np
from scipy.spatial import ConvexHull
import trimesh


FRANKA = ERD / 'panda_description/meshes/collision'


def outside_hull(points: np.ndarray, hull: coal.ConvexBase) -> float:
    """Return how far [m] the points reach out of a coal polytope (<= 0: all inside).

    The largest signed distance to the polytope's face planes (scipy's hull of its
    vertices): outside, a lower bound of the distance; inside, minus the depth.
    """
    planes = ConvexHull(np.asarray(hull.points())).equations
    return float((points @ planes[:, :3].T + planes[:, 3]).max(axis=1).max())


def outside_spheres(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> float:
    """Return the largest distance [m] of a point outside the union of the spheres."""
    gaps = np.linalg.norm(points[:, None] - centres[None], axis=2) - radii
    return float(gaps.min(axis=1).max())


def main() -> None:
    """Measure every mesh body; write bench/results/containment.md."""
    rows = []
    for robot, _ in ROBOTS:
        geometry = RobotGeometry(robot.chain(), package_dirs=[str(ERD.parent.parent)])
        for name, obj, spheres in zip(geometry.names, geometry.geometry.geometryObjects,
                                      geometry.spheres):
            if not Path(obj.meshPath).is_file():
                continue
            mesh = trimesh.load(obj.meshPath, force='mesh')
            mesh.apply_scale(np.asarray(obj.meshScale))
            vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces,
                                                               0.002)
            surface = np.asarray(vertices)
            convex = isinstance(obj.geometry, coal.ConvexBase)
            franka = FRANKA / obj.meshPath.rsplit('/', 1)[1]
            source = ('franka_description' if franka.is_file()
                      and Path(obj.meshPath).read_bytes() == franka.read_bytes() else '')
            rows.append([robot.name, name, source or '-', len(mesh.faces),
                         'convex hull' if convex else 'triangles',
                         1e3 * outside_hull(surface, obj.geometry) if convex else 0.0,
                         1e2 * (mesh.convex_hull.volume / mesh.volume - 1)
                         if mesh.is_watertight else float('nan'),
                         len(spheres.radii),
                         1e3 * outside_spheres(surface, spheres.centres, spheres.radii),
                         1e3 * spheres.overshoot])
    write_table(
        'containment', 'Planning geometry against the collision meshes it stands for',
        ['robot', 'body', 'mesh file is', 'triangles', 'exact queries on',
         'mesh surface outside it [mm]', 'hull larger than mesh [%]', 'spheres',
         'mesh surface outside the spheres [mm]', 'spheres beyond the hull, max [mm]'],
        rows,
        'Each body in its own frame (containment holds in every configuration). Surface: the '
        "mesh's triangles split until no edge is longer than 2 mm, vertices included; "
        'negative distances are inside. "Mesh file is franka_description": byte-equal to '
        "example-robot-data's copy of franka_description's collision mesh. A hull larger "
        'than its mesh by more than 1 % is not used: that mesh keeps its triangles (a body '
        'inside them then counts as clear of them; the spheres still bound it).')


if __name__ == '__main__':
    main()

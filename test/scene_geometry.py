# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The tests' own collision model: coal shapes from the URDF, placed by yourdfpy's FK.

Independent of dq_planner's geometry (Pinocchio's GeometryModel, its reduction, pairs and
padding): the URDF's ``<collision>`` elements are read here with yourdfpy and lxml
(a cylinder named in ``<collision_checking><capsule>`` is a capsule, as the URDF says),
meshes with trimesh (``package://dq_planner/`` is this checkout; a closed convex mesh is
the polytope of its own faces, another mesh its triangles), every link is placed by
yourdfpy's forward kinematics, and each clearance is one ``coal.distance`` between two
shapes the test built.
"""

from __future__ import annotations

from pathlib import Path

import coal
from lxml import etree
import numpy as np
import trimesh
import yourdfpy


ROOT = Path(__file__).resolve().parents[1]


def mesh_shape(filename: str, package_dirs=()) -> coal.CollisionGeometry:
    """Return the coal shape of a URDF mesh: a polytope if closed and convex, else triangles.

    ``package://dq_planner/...`` is read from this checkout, other packages from
    ``package_dirs``.
    """
    path = filename.removeprefix('file://')
    if filename.startswith('package://'):
        package, relative = filename.removeprefix('package://').split('/', 1)
        roots = [ROOT] if package == 'dq_planner' else [Path(d) / package for d in package_dirs]
        found = [r / relative for r in roots if (r / relative).is_file()]
        if not found:
            raise FileNotFoundError(f'{filename}: not in {roots}')
        path = str(found[0])
    mesh = trimesh.load(path, force='mesh')
    points = coal.StdVec_Vec3s()
    for point in np.asarray(mesh.vertices, dtype=float):
        points.append(point)
    triangles = coal.StdVec_Triangle()
    for a, b, c in np.asarray(mesh.faces):
        triangles.append(coal.Triangle(int(a), int(b), int(c)))
    if mesh.is_watertight and mesh.convex_hull.volume <= 1.01 * mesh.volume:
        return coal.Convex(points, triangles)
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(mesh.faces), len(mesh.vertices))
    model.addSubModel(points, triangles)
    model.endModel()
    return model


def _transform(matrix: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.asarray(matrix[:3, :3]), np.asarray(matrix[:3, 3]))


class ArmGeometry:
    """The arm's collision shapes by link, placed at joint positions by yourdfpy."""

    def __init__(self, urdf_path, base_link: str, others: dict | None = None,
                 package_dirs=()) -> None:
        """Read the URDF's collision shapes (boxes, spheres, cylinders, capsules, meshes).

        ``others``: positions of joints the queries do not name (fingers; else zero).
        ``package_dirs``: where packages other than dq_planner are found.
        """
        self.others = dict(others or {})
        self.robot = yourdfpy.URDF.load(str(urdf_path), load_meshes=False,
                                        build_collision_scene_graph=False)
        self.base_link = base_link
        root = etree.parse(str(urdf_path)).getroot()
        capsules = {c.get('name') for c in root.iterfind('link/collision_checking/capsule')}
        self.shapes = []  # (link, shape, 4x4 origin in the link frame)
        for link in self.robot.robot.links:
            for collision in link.collisions:
                geometry = collision.geometry
                origin = np.eye(4) if collision.origin is None else collision.origin
                if geometry.box is not None:
                    shape = coal.Box(*geometry.box.size)
                elif geometry.sphere is not None:
                    shape = coal.Sphere(geometry.sphere.radius)
                elif geometry.cylinder is not None:
                    kind = coal.Capsule if collision.name in capsules else coal.Cylinder
                    shape = kind(geometry.cylinder.radius, geometry.cylinder.length)
                else:
                    shape = mesh_shape(geometry.mesh.filename, package_dirs)
                self.shapes.append((link.name, shape, origin))

    def attach(self, link: str, shape: coal.CollisionGeometry, origin: np.ndarray) -> None:
        """Add a held part: ``shape`` at the 4x4 ``origin`` in ``link``'s frame, moving with it."""
        self.shapes.append((link, shape, np.asarray(origin, dtype=float)))

    def placed(self, joint_names, q) -> list[tuple[str, coal.CollisionGeometry, np.ndarray]]:
        """Return (link, shape, 4x4 pose in the base frame) of every shape at q."""
        cfg = {**self.others, **dict(zip(joint_names, np.asarray(q, dtype=float)))}
        self.robot.update_cfg({n: cfg.get(n, 0.0) for n in self.robot.actuated_joint_names})
        return [(link, shape, np.array(self.robot.get_transform(link, self.base_link)) @ origin)
                for link, shape, origin in self.shapes]

    def clearance(self, joint_names, q, obstacles, exclude=()) -> float:
        """Return the smallest distance [m] of any robot shape to any obstacle at q.

        ``obstacles``: (coal shape, 4x4 pose in the base frame) pairs; links in
        ``exclude`` are left out.
        """
        request, best = coal.DistanceRequest(), np.inf
        for link, shape, pose in self.placed(joint_names, q):
            if link in exclude:
                continue
            for obstacle, where in obstacles:
                result = coal.DistanceResult()
                coal.distance(shape, _transform(pose), obstacle, _transform(where), request,
                              result)
                best = min(best, result.min_distance)
        return best

    def self_clearance(self, joint_names, q, pairs) -> float:
        """Return the smallest distance [m] between the shapes of the link pairs at q."""
        placed = self.placed(joint_names, q)
        request, best = coal.DistanceRequest(), np.inf
        for a, b in pairs:
            for link_a, shape_a, pose_a in placed:
                for link_b, shape_b, pose_b in placed:
                    if (link_a, link_b) == (a, b):
                        result = coal.DistanceResult()
                        coal.distance(shape_a, _transform(pose_a), shape_b, _transform(pose_b),
                                      request, result)
                        best = min(best, result.min_distance)
        return best


def box(size, position) -> tuple[coal.Box, np.ndarray]:
    """Return an obstacle box of full side lengths ``size`` centred at ``position`` (base)."""
    pose = np.eye(4)
    pose[:3, 3] = position
    return coal.Box(*size), pose


def scene_obstacles(scene) -> list[tuple[coal.CollisionGeometry, np.ndarray]]:
    """Return a planning scene's objects as the test's own coal shapes with 4x4 poses (base).

    One primitive an object, at the object's pose; dimensions as shape_msgs/SolidPrimitive
    (box sides, sphere radius, cylinder height and radius).
    """
    found = []
    for obj in scene.objects:
        (primitive,) = obj.primitives
        d = primitive.dimensions
        shape = {'box': lambda: coal.Box(*d), 'sphere': lambda: coal.Sphere(d[0]),
                 'cylinder': lambda: coal.Cylinder(d[1], d[0])}[primitive.shape]()
        w, x, y, z = obj.pose.orientation
        pose = np.eye(4)
        pose[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
        pose[:3, 3] = obj.pose.position
        found.append((shape, pose))
    return found

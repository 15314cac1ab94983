# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The collision bodies' shapes as the queries take them, and the compiled kernel over them.

Bounding spheres, convex hulls (coal's polytopes, for GJK), the scene's primitives as coal
shapes, how fast each body can move per unit of each joint, and the
:class:`~dq_planner.collision_kernel.SphereKernel` built from a geometry model, its sphere
sets and its pairs. Frames: a body's shape in its own frame, placements in its joint's.
"""

from __future__ import annotations

import coal
from dq_planner import collision_kernel
from dq_planner.robot import RobotChain
from dq_planner.scene import Primitive
from dq_planner.sphere_fit import mesh_triangles, Spheres
import numpy as np
import pinocchio as pin


# A mesh whose convex hull's volume exceeds its own by at most this fraction is its hull.
CONVEX_VOLUME_EXCESS = 0.01
# The order a mesh's vertices are tried in as points on it (shuffled, seeded).
SURFACE_SEED = 0


def bounding_sphere(geometry: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """Return (centre in the object's frame, radius [m]) of a sphere holding the shape."""
    if isinstance(geometry, coal.Sphere):
        return np.zeros(3), float(geometry.radius)
    if isinstance(geometry, coal.Box):
        return np.zeros(3), float(np.linalg.norm(geometry.halfSide))
    if isinstance(geometry, coal.Capsule):
        return np.zeros(3), float(geometry.radius + geometry.halfLength)
    if isinstance(geometry, coal.Cylinder):
        return np.zeros(3), float(np.hypot(geometry.radius, geometry.halfLength))
    geometry.computeLocalAABB()
    return np.array(geometry.aabb_center), float(geometry.aabb_radius)


def mesh_hull(geometry: coal.CollisionGeometry) -> tuple[np.ndarray, bool] | None:
    """Return (the hull's corners (n, 3) [m, mesh frame], whether it is the mesh) of a mesh.

    None for what is not a mesh of at least 4 triangles with a solid hull. The hull is the
    mesh when the mesh is closed and convex: the hull's volume is within
    CONVEX_VOLUME_EXCESS of the mesh's own (signed, by the divergence theorem), so it
    holds the mesh and adds almost nothing. Any hull holds its mesh.
    """
    if not isinstance(geometry, coal.BVHModelBase) or geometry.num_tris < 4:
        return None
    points = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
    corners = points[mesh_triangles(geometry)]
    volume = abs(float(np.einsum('ij,ij->i', corners[:, 0],
                                 np.cross(corners[:, 1], corners[:, 2])).sum())) / 6
    # Imported here, as in sphere_fit: the geometry is built in a child of the core server,
    # and the processes it is sent to stay without scipy (about 35 MiB each).
    from scipy.spatial import ConvexHull, QhullError
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    return points[hull.vertices], 0 < volume and hull.volume <= volume * (1 + CONVEX_VOLUME_EXCESS)


def surface_points(geometry: coal.CollisionGeometry) -> np.ndarray | None:
    """Return the vertices (n, 3) [m, mesh frame] of a mesh, shuffled; None for a primitive.

    Every one lies on the body, so each bounds its distance to anything from above. Shuffled
    (seeded): a check that stops at the first one close enough meets a region of the mesh
    sooner than in the file's order, where neighbours follow each other.
    """
    if not isinstance(geometry, coal.BVHModelBase) or geometry.num_vertices == 0:
        return None
    points = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
    return points[np.random.default_rng(SURFACE_SEED).permutation(len(points))]


def convex_polytope(vertices: np.ndarray) -> coal.ConvexBase:
    """Return coal's polytope (queried by GJK) of the convex hull of ``vertices`` (n, 3)."""
    points = coal.StdVec_Vec3s()
    for point in vertices:
        points.append(point)
    return coal.Convex.convexHull(points, True, None)


def shape_of(primitive: Primitive) -> coal.CollisionGeometry:
    """Return the coal shape of a scene primitive (dimensions as shape_msgs/SolidPrimitive)."""
    d = primitive.dimensions
    if primitive.shape == 'box':
        return coal.Box(*d)
    if primitive.shape == 'sphere':
        return coal.Sphere(d[0])
    return coal.Cylinder(d[1], d[0])  # SolidPrimitive stores (height, radius)


def placed(spheres: Spheres, placement: pin.SE3) -> Spheres:
    """Return a body's spheres (its own frame) in its joint's frame, the body at ``placement``."""
    return Spheres(spheres.centres @ placement.rotation.T + placement.translation,
                   spheres.radii, spheres.overshoot)


def body_rates(model: pin.Model, chain: RobotChain, geometry: pin.GeometryModel,
               padding: float) -> np.ndarray:
    """Return (bodies, dof): how far [m] any point of each body moves per unit of each joint.

    A revolute joint moves a point at most its distance from the joint's origin per radian;
    that distance is bounded by the lengths of the links between them, the farthest travel
    of every prismatic joint between them, and the body's bounding sphere (and padding),
    whatever the configuration. A prismatic joint moves every point beyond it by its own
    motion. Bodies fixed in the world have zero rates.
    """
    placements = model.jointPlacements
    rates = np.zeros((len(geometry.geometryObjects), chain.dof))
    for body, obj in enumerate(geometry.geometryObjects):
        centre, radius = bounding_sphere(obj.geometry)
        reach = float(np.linalg.norm(obj.placement.act(centre))) + radius + padding
        for joint in range(obj.parentJoint, 0, -1):
            kind = chain.joints[joint - 1]
            rates[body, joint - 1] = 1.0 if kind.kind == 'prismatic' else reach
            reach += float(np.linalg.norm(placements[joint].translation))
            if kind.kind == 'prismatic':  # it carries the body up to its travel farther
                reach += max(abs(kind.lower), abs(kind.upper))
    return rates


def sphere_kernel(model: pin.Model, geometry: pin.GeometryModel, spheres: dict[int, Spheres],
                  first: np.ndarray, second: np.ndarray, pad: np.ndarray,
                  fine: dict[int, Spheres] | None = None) -> collision_kernel.SphereKernel:
    """Return the compiled bounds of the pairs (first[k], second[k]) less pad[k].

    Bodies in ``spheres`` (index -> spheres in the joint's frame) are sphere sets; every
    other body must be a box, sphere or cylinder fixed in the world. Bodies in ``fine``
    (the same way) get those as their fine twins.
    """
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axis, prismatic = [np.zeros(3)], [0]
    for j in range(1, model.njoints):
        motion = np.asarray(data.joints[j].S).reshape(6, -1)[:, 0]
        prismatic.append(int(np.linalg.norm(motion[:3]) > 0))
        axis.append(motion[:3] if prismatic[-1] else motion[3:])
    placement = [np.concatenate([m.rotation.ravel(), m.translation])
                 for m in model.jointPlacements]
    kind, joint, frame, dims, centre, radius, ranges = [], [], [], [], [], [], []
    centres, radii = [np.zeros((0, 3))], [np.zeros(0)]
    count = 0

    def add_spheres(body: Spheres) -> None:
        """Add a sphere set as the body whose joint and frame were added last."""
        nonlocal count
        middle, reach = collision_kernel.enclosing_sphere(body.centres, body.radii)
        kind.append(collision_kernel.SPHERES)
        dims.append(np.zeros(3))
        centre.append(middle)
        radius.append(reach)
        ranges.append((count, count + len(body.radii)))
        centres.append(body.centres)
        radii.append(body.radii)
        count += len(body.radii)

    for i, obj in enumerate(geometry.geometryObjects):
        m = obj.placement
        frame.append(np.concatenate([m.rotation.ravel(), m.translation]))
        joint.append(obj.parentJoint)
        if i in spheres:
            add_spheres(spheres[i])
            continue
        shape = obj.geometry
        if obj.parentJoint != 0:
            raise ValueError(f'{obj.name}: a moving body must be covered by spheres')
        if isinstance(shape, coal.Box):
            kind.append(collision_kernel.BOX)
            dims.append(np.asarray(shape.halfSide))
        elif isinstance(shape, coal.Sphere):
            kind.append(collision_kernel.BALL)
            dims.append(np.array([shape.radius, 0.0, 0.0]))
        elif isinstance(shape, coal.Cylinder):
            kind.append(collision_kernel.CYLINDER)
            dims.append(np.array([shape.radius, shape.halfLength, 0.0]))
        else:
            raise ValueError(f'{obj.name}: a world body must be a box, sphere or cylinder')
        centre.append(m.translation)
        radius.append(bounding_sphere(shape)[1])
        ranges.append((count, count))
    twins = list(range(len(kind)))
    for i, twin in sorted((fine or {}).items()):
        twins[i] = len(kind)
        joint.append(joint[i])
        frame.append(frame[i])
        add_spheres(twin)
    return collision_kernel.SphereKernel(
        list(model.parents), placement, axis, prismatic, kind, joint,
        [a for a, _ in ranges], [b for _, b in ranges], frame, dims, centre, radius,
        np.vstack(centres), np.concatenate(radii), first, second, pad, twins)

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Balls that lie inside a concave mesh, to prove another body inside it.

The kernel's spheres contain a body and prove it clear; balls inside it prove the
opposite: a point of another body (a vertex of its mesh) inside one of them is inside the
mesh, so the two bodies overlap, and a check can say "in contact" without coal's queries of
two meshes (0.1-0.3 ms a pair). A ball is centred on a voxel deep in the mesh's solid
(:func:`~dq_planner.sphere_fit.mesh_solid`), its radius the centre's distance to the
triangles (coal's), kept only if the centre is inside the mesh by its winding number:
the voxel grid fills pockets with narrow openings (and closed cavities), whose centres are
outside. The deepest voxels are tried first, each outside the balls already tried (an
outside centre's ball is outside too). Frames: the mesh's [m].
"""

from __future__ import annotations

import coal
from dq_planner.sphere_fit import (cached_fit, mesh_solid, mesh_triangles, Spheres,
                                   surface_distances)
import numpy as np


# Balls per mesh at most (a check tries every vertex it takes against each).
INNER_BALLS = 32
# Smaller balls are not kept [m]: a vertex rarely lands in one.
SMALLEST = 0.003
# Deep voxels tried per ball wanted, at most (each costs a distance and a winding number).
TRIED = 8
# A centre is inside when its winding number is above this (1 inside a closed mesh).
INSIDE = 0.99


def inner_balls(mesh: coal.BVHModelBase, count: int = INNER_BALLS) -> Spheres:
    """Return up to ``count`` balls inside a mesh's solid (its frame), largest first.

    Kept between runs as the sphere fits are, with a checksum: a damaged set is made again
    (checking each ball inside again when read would cost 20-80 ms a mesh).
    """
    points = np.asarray(mesh.vertices(), dtype=float).reshape(-1, 3)
    triangles = points[mesh_triangles(mesh)]
    return cached_fit(f'inner{count},{SMALLEST},{TRIED},{INSIDE}', (triangles,), None,
                      lambda: _deepest(mesh, triangles, count))


def winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Return the generalised winding number of the triangles (m, 3, 3) at each point (n, 3)."""
    found = np.empty(len(points))
    for i, point in enumerate(points):
        a, b, c = (triangles[:, k] - point for k in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        det = np.einsum('ij,ij->i', a, np.cross(b, c))
        dot = (la * lb * lc + np.einsum('ij,ij->i', a, b) * lc
               + np.einsum('ij,ij->i', b, c) * la + np.einsum('ij,ij->i', c, a) * lb)
        found[i] = abs(2 * np.arctan2(det, dot).sum()) / (4 * np.pi)
    return found


def _deepest(mesh: coal.BVHModelBase, triangles: np.ndarray, count: int) -> Spheres:
    """Return the balls of the deepest solid voxels, none centred in another (see module)."""
    from scipy import ndimage
    origin, voxel, solid = mesh_solid(mesh)
    depth = ndimage.distance_transform_edt(solid)  # [voxels] to the nearest empty one
    index = np.argwhere(depth * voxel >= SMALLEST)
    order = np.argsort(-depth[tuple(index.T)], kind='stable')
    # Balls seen, inside (kept) or outside (a centre outside the mesh: no triangle is
    # nearer than its radius, so the whole ball is outside): no centre is tried in one.
    seen, reach, inside = np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool)
    for centre in origin + (index[order] + 0.5) * voxel:
        if inside.sum() == count or len(reach) == TRIED * count:
            break
        if np.any(np.linalg.norm(seen - centre, axis=1) < reach):
            continue
        (radius,) = surface_distances(mesh, centre[None])
        seen, reach = np.vstack([seen, centre]), np.append(reach, radius)
        inside = np.append(inside, radius >= SMALLEST
                           and winding_numbers(centre[None], triangles)[0] > INSIDE)
    centres, radii = seen[inside], reach[inside]
    order = np.argsort(-radii, kind='stable')
    return Spheres(centres[order], radii[order], 0.0)

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Spheres that contain a collision body, for the compiled distance kernel.

A body covered by spheres is never farther from anything than its spheres are, so a
distance between sphere sets is a lower bound of the bodies' exact distance: the kernel
(:mod:`dq_planner.collision_kernel`) answers "clear by at least c" from spheres alone and
leaves only the pairs it cannot clear to coal's exact query.

Capsules become chains of spheres (closed form). Boxes, cylinders and convex meshes are
covered through their convex hull H = {x : A x <= b}: a sphere centred at an interior
point p with radius ``d_in(p) + overshoot`` (d_in the distance to H's boundary) reaches at
most ``overshoot`` beyond H, and spheres are chosen greedily until they cover dense
samples of H's surface and interior. A concave mesh is covered the same way through its
own solid (:func:`mesh_spheres`: voxels inside it, d_in the distance to its triangles), not
its hull, whose space beyond the mesh would loosen every bound. Last, every triangle of the
body is made to lie in one sphere (cut into smaller triangles where none holds it, and a
sphere grown where a small piece is still out), so the spheres contain the body's surface
exactly. Each body gets two covers: :func:`body_spheres` (HULL_OVERSHOOT, few spheres, for
the kernel's first pass) and :func:`fine_spheres` (FINE_OVERSHOOT, about 3x as many, for
the pairs the first cannot clear). Centres and radii are in the shape's own frame [m].
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
import hashlib
import os
from pathlib import Path
import tempfile
import threading
from typing import Callable

import coal
import numpy as np


# How far [m] the spheres may reach beyond the body they cover, before the final check.
OVERSHOOT = 0.004
# The same for shapes covered through their hull (boxes, cylinders, meshes): fewer spheres.
HULL_OVERSHOOT = 0.01
# The same for the finer sets (the kernel's second pass, for pairs the first cannot clear).
FINE_OVERSHOOT = 0.005
# Sample spacing [m] over the hull's surface; the interior is sampled at twice this.
PITCH = 0.008
# Candidate centres per body at most: the interior grid is coarsened until it fits.
MAX_CANDIDATES = 3000
# Random surface points to cover per body at most.
MAX_SURFACE_SAMPLES = 4000
# Halvings of a triangle no single sphere holds before a sphere grows to hold it.
SUBDIVISIONS = 5
# A concave mesh's voxel grid at most, and the points that mark its surface on it: a large
# body gets larger voxels.
MAX_VOXELS = 4_000_000
MAX_MARKS = 2_000_000
# Pieces of triangles at most, when triangles no single sphere holds are cut (memory).
MAX_PIECES = 400_000
# Sides of the polygon that stands in for a cylinder's rims (circumscribed).
CYLINDER_SIDES = 32
SEED = 0
# Fits of hull-covered shapes are kept between runs (a mesh robot's take seconds), under a
# digest of the shape, of every constant above and of a fine fit's overshoot (in its kind);
# bump the version when the fit changes.
CACHE_VERSION = 1
# Fits kept in memory, the least recently asked for dropped first.
MEMORY_FITS = 256
# What a fit's file holds (and its checksum).
FIT_FIELDS = ('centres', 'radii', 'overshoot')
_memory: OrderedDict[str, Spheres] = OrderedDict()
_triangles: OrderedDict[int, tuple[coal.BVHModelBase, np.ndarray]] = OrderedDict()
_memory_lock = threading.Lock()


@dataclass(frozen=True)
class Spheres:
    """Sphere centres (n, 3) and radii (n,) [m] in a body's frame, with their overshoot.

    ``overshoot`` [m] bounds how far any sphere reaches beyond the body's convex hull (for
    capsules and spheres, beyond the body itself).
    """

    centres: np.ndarray
    radii: np.ndarray
    overshoot: float


def capsule_spheres(radius: float, half_length: float,
                    overshoot: float = OVERSHOOT) -> Spheres:
    """Return spheres covering a capsule along z (segment [-h, h], radius r).

    n + 1 centres spaced 2h/n along the axis, each of radius sqrt(r^2 + (h/n)^2): every
    point within r of the segment is within that of its nearest centre.
    """
    reach = np.sqrt((radius + overshoot) ** 2 - radius ** 2)
    segments = max(1, int(np.ceil(half_length / reach))) if half_length > 0 else 0
    z = np.linspace(-half_length, half_length, segments + 1)
    big = float(np.hypot(radius, half_length / segments)) if segments else radius
    centres = np.column_stack((np.zeros_like(z), np.zeros_like(z), z))
    return Spheres(centres, np.full(len(z), big), big - radius)


def shape_points(geometry: coal.CollisionGeometry) -> np.ndarray:
    """Return points (n, 3) whose convex hull contains the shape (its own frame)."""
    if isinstance(geometry, coal.Box):
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * np.asarray(geometry.halfSide)
    if isinstance(geometry, coal.Cylinder):
        angles = np.linspace(0, 2 * np.pi, CYLINDER_SIDES, endpoint=False)
        rim = geometry.radius / np.cos(np.pi / CYLINDER_SIDES)
        ring = np.column_stack((rim * np.cos(angles), rim * np.sin(angles)))
        h = geometry.halfLength
        return np.vstack([np.column_stack((ring, np.full(len(ring), z))) for z in (-h, h)])
    if isinstance(geometry, coal.Sphere | coal.Capsule):
        raise TypeError('spheres and capsules are covered in closed form')
    if isinstance(geometry, coal.ConvexBase):
        return np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
    return np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)


def mesh_triangles(geometry: coal.BVHModelBase) -> np.ndarray:
    """Return a mesh's triangles as vertex indices (m, 3), read-only.

    coal's bindings give one index at a time (30 ms for 5000 triangles in a slow hour), and
    a body's hull, covers and inner balls each ask: the answers for the MEMORY_FITS
    objects last asked about are kept, each with its object (so no other takes its id).
    A new Python object for the same mesh (each access to a GeometryObject's geometry
    makes one) is read again.
    """
    with _memory_lock:
        held = _triangles.get(id(geometry))
        if held is not None and held[0] is geometry:
            _triangles.move_to_end(id(geometry))
            return held[1]
    found = np.array([[geometry.tri_indices(i)[k] for k in range(3)]
                      for i in range(geometry.num_tris)], dtype=int).reshape(-1, 3)
    found.setflags(write=False)
    with _memory_lock:
        _triangles[id(geometry)] = (geometry, found)
        if len(_triangles) > MEMORY_FITS:
            _triangles.popitem(last=False)
    return found


def _hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (A, b, triangles (m, 3, 3)) of the hull A x <= b of the points.

    A flat or degenerate point set is replaced by its bounding box, thickened to 1 mm.
    """
    # scipy is imported where it is used (here and below): spheres are fitted in a child
    # of the core server, and the node and core processes that receive them stay without
    # it (about 35 MiB a process).
    from scipy.spatial import ConvexHull, QhullError
    try:
        hull = ConvexHull(points)
    except QhullError:
        low, high = points.min(axis=0) - 5e-4, points.max(axis=0) + 5e-4
        corners = np.array(np.meshgrid(*zip(low, high))).reshape(3, -1).T
        hull = ConvexHull(corners)
    return hull.equations[:, :3], -hull.equations[:, 3], hull.points[hull.simplices]


def _doubled_areas(triangles: np.ndarray) -> np.ndarray:
    """Return twice the area of each triangle (m, 3, 3) [m^2]: |(b - a) x (c - a)|."""
    return np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                   triangles[:, 2] - triangles[:, 0]), axis=1)


def _random_surface(triangles: np.ndarray, count: int,
                    rng: np.random.Generator) -> np.ndarray:
    """Return ``count`` points uniform over the triangles' area."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    area = _doubled_areas(triangles)
    pick = rng.choice(len(triangles), count, p=area / area.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return a[pick] + u[:, None] * (b - a)[pick] + v[:, None] * (c - a)[pick]


def _interior_grid(low: np.ndarray, high: np.ndarray, pitch: float, inside) -> np.ndarray:
    axes = [np.arange(lo + pitch / 2, hi, pitch) if hi - lo > pitch else
            np.array([(lo + hi) / 2]) for lo, hi in zip(low, high)]
    grid = np.array(np.meshgrid(*axes, indexing='ij')).reshape(3, -1).T
    return grid[inside(grid) > 0]


def hull_spheres(points: np.ndarray, overshoot: float = HULL_OVERSHOOT,
                 pitch: float = PITCH, body: np.ndarray | None = None) -> Spheres:
    """Return spheres covering the convex hull of ``points`` (n, 3) [m].

    ``body`` (m, 3, 3): the body's own triangles (a mesh's), which the spheres must
    contain; by default the hull's.
    """
    normals, offsets, triangles = _hull(points)

    def depth(x: np.ndarray) -> np.ndarray:  # distance inside the hull (< 0 outside)
        return (offsets - x @ normals.T).min(axis=1)

    low, high = points.min(axis=0), points.max(axis=0)
    step = pitch
    candidates = _interior_grid(low, high, step, depth)
    while len(candidates) > MAX_CANDIDATES:
        step *= 1.25
        candidates = _interior_grid(low, high, step, depth)
    rng = np.random.default_rng(SEED)
    area = float(_doubled_areas(triangles).sum())
    own = (np.zeros((0, 3)) if body is None
           else _random_surface(body, MAX_SURFACE_SAMPLES, rng))
    samples = np.vstack([triangles.reshape(-1, 3), _random_surface(
        triangles, int(min(MAX_SURFACE_SAMPLES, 2 * area / pitch ** 2)), rng),
        own[:MAX_SURFACE_SAMPLES], _interior_grid(low, high, 2 * pitch, depth)])
    middle = points.mean(axis=0)

    def inward(x: np.ndarray) -> np.ndarray:  # just inside a surface point, to reach it
        towards = middle - x
        return x + towards * (0.5 * overshoot / np.maximum(
            np.linalg.norm(towards, axis=1, keepdims=True), 1e-12))

    centres, radii = _greedy_cover(candidates, samples, inward(samples), depth, overshoot)
    radii = _contain_triangles(centres, radii, triangles if body is None else body)
    return Spheres(centres, radii, float((radii - depth(centres)).max()))


def mesh_spheres(mesh: coal.BVHModelBase, overshoot: float = HULL_OVERSHOOT,
                 pitch: float = PITCH) -> Spheres:
    """Return spheres covering a mesh's own volume, not its hull (for concave meshes) [m].

    The mesh's solid is found on a voxel grid of half the pitch (coarser for a body so
    large that the grid would pass MAX_VOXELS): voxels within one voxel of the surface are
    its shell (every voxel the surface passes through is among them), and
    the voxels the shell encloses, less the shell, lie wholly inside. Those are the
    candidate centres, each with radius ``d + overshoot`` for d its exact distance to the
    surface (coal's), so that it reaches at most ``overshoot`` beyond the mesh; a surface
    sample none covers becomes a centre of radius ``overshoot`` itself. Pockets whose
    opening is narrower than about two voxels count as solid. Last, every triangle is made
    to lie in one sphere, as for hulls.
    """
    points = np.asarray(mesh.vertices(), dtype=float).reshape(-1, 3)
    triangles = points[mesh_triangles(mesh)]
    origin, voxel, solid = mesh_solid(mesh, pitch)

    def depth(x: np.ndarray) -> np.ndarray:  # to the surface, for points in the solid
        return np.maximum(surface_distances(mesh, x), 0.0)

    def centres_every(stride: int) -> np.ndarray:
        index = np.argwhere(solid[::stride, ::stride, ::stride]) * stride
        return origin + (index + 0.5) * voxel

    def at_most(count: int, stride: int) -> np.ndarray:  # the finest grid within count
        found = centres_every(stride)
        while len(found) > count:
            stride += 1
            found = centres_every(stride)
        return found

    candidates = at_most(MAX_CANDIDATES, max(1, round(pitch / voxel)))
    rng = np.random.default_rng(SEED)
    corners = points[rng.permutation(len(points))[:MAX_SURFACE_SAMPLES]]
    samples = np.vstack([corners, _random_surface(triangles, MAX_SURFACE_SAMPLES, rng),
                         at_most(MAX_SURFACE_SAMPLES, max(1, round(2 * pitch / voxel)))])
    centres, radii = _greedy_cover(candidates, samples, samples, depth, overshoot)
    radii = _contain_triangles(centres, radii, triangles)
    return Spheres(centres, radii, float((radii - depth(centres)).max()))


def mesh_solid(mesh: coal.BVHModelBase, pitch: float = PITCH
               ) -> tuple[np.ndarray, float, np.ndarray]:
    """Return (origin (3,), voxel [m], solid (i, j, k) bool) of a mesh's voxel grid.

    Voxel (i, j, k) spans origin + [i, i + 1) * voxel (and so on); ``solid`` marks the
    voxels the surface's shell (the voxels within one voxel of it) encloses, less the
    shell (see :func:`mesh_spheres`). Voxels of half the pitch, coarser for a large body.
    """
    from scipy import ndimage
    points = np.asarray(mesh.vertices(), dtype=float).reshape(-1, 3)
    triangles = points[mesh_triangles(mesh)]
    area = float(_doubled_areas(triangles).sum()) / 2
    # A large body (a robot's pedestal) gets larger voxels: the grid and its marks (about
    # the area over (voxel / 4)^2, _surface_grid) stay within MAX_VOXELS and MAX_MARKS.
    extent = np.ptp(points, axis=0) + 4 * pitch
    voxel = max(pitch / 2, float(np.prod(extent) / MAX_VOXELS) ** (1 / 3),
                4 * float(np.sqrt(area / MAX_MARKS)))
    origin = points.min(axis=0) - 2 * voxel
    shape = np.ceil((points.max(axis=0) + 2 * voxel - origin) / voxel).astype(int)
    marks = _surface_grid(triangles, voxel / 2)
    occupied = np.zeros(shape, dtype=bool)
    occupied[tuple(np.floor((marks - origin) / voxel).astype(int).T)] = True
    shell = ndimage.binary_dilation(occupied, np.ones((3, 3, 3), dtype=bool))
    return origin, voxel, ndimage.binary_fill_holes(shell) & ~shell


def surface_distances(mesh: coal.BVHModelBase, points: np.ndarray) -> np.ndarray:
    """Return each point's (n, 3) distance to the mesh's triangles [m], coal's (>= 0)."""
    probe, request = coal.Sphere(1e-12), coal.DistanceRequest()
    found = np.empty(len(points))
    for i, centre in enumerate(points):
        found[i] = coal.distance(mesh, coal.Transform3s(), probe,
                                 coal.Transform3s(np.eye(3), centre), request,
                                 coal.DistanceResult())
    return found


def _surface_grid(triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Return points on the triangles (m, 3, 3), every point of them within ``spacing``.

    Each triangle in rows parallel to its longest edge, at most ``spacing / 2`` apart, each
    row sampled at most ``spacing / 2`` apart: about its area over (spacing / 2)^2 points,
    however thin it is [m].
    """
    step = spacing / 2
    sides = np.linalg.norm(triangles - np.roll(triangles, -1, axis=1), axis=2)  # i -> i+1
    first = sides.argmax(axis=1)
    index = np.arange(len(triangles))
    p0 = triangles[index, first]
    p1 = triangles[index, (first + 1) % 3]
    apex = triangles[index, (first + 2) % 3]
    length = sides[index, first]
    height = _doubled_areas(triangles) / np.maximum(length, 1e-300)
    steps = np.maximum(1, np.ceil(height / step)).astype(int)  # rows - 1, per triangle
    row_tri = np.repeat(index, steps + 1)
    t = (np.arange(len(row_tri)) - np.repeat(np.cumsum(steps + 1) - steps - 1, steps + 1)
         ) / steps[row_tri]
    counts = np.maximum(1, np.ceil(length[row_tri] * (1 - t) / step)).astype(int) + 1
    row = np.repeat(np.arange(len(t)), counts)
    u = (np.arange(len(row)) - np.repeat(np.cumsum(counts) - counts, counts)) / (counts[row] - 1)
    tri, t = row_tri[row], t[row][:, None]
    starts = p0[tri] + t * (apex[tri] - p0[tri])
    return starts + u[:, None] * (p1[tri] + t * (apex[tri] - p1[tri]) - starts)


def _greedy_cover(candidates: np.ndarray, samples: np.ndarray, moved: np.ndarray, depth,
                  overshoot: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (centres, radii) chosen greedily until every sample (n, 3) lies in one.

    Each candidate's radius is ``depth + overshoot``; a sample no candidate covers makes
    its ``moved`` point (n, 3) a candidate for the next round.
    """
    from scipy.spatial.distance import cdist
    chosen_centres, chosen_radii = [], []
    uncovered = np.ones(len(samples), dtype=bool)
    while uncovered.any():
        radii = np.maximum(depth(candidates), 0.0) + overshoot
        todo = samples[uncovered]
        # (samples, candidates): a sample's row is what covering it takes from each gain.
        covered_by = (cdist(todo, candidates) <= radii).astype(np.float32)
        left = np.ones(len(todo), dtype=np.float32)
        gain = covered_by.sum(axis=0)
        while gain.max(initial=0.0) > 0:
            best = int(np.argmax(gain))
            chosen_centres.append(candidates[best])
            chosen_radii.append(radii[best])
            newly = np.flatnonzero(covered_by[:, best] * left)
            left[newly] = 0
            gain -= covered_by[newly].sum(axis=0)
        index = np.flatnonzero(uncovered)
        uncovered[index[left == 0]] = False
        missed = np.flatnonzero(uncovered)
        candidates = moved[missed]
    return np.array(chosen_centres), np.array(chosen_radii)


def _quarters(triangles: np.ndarray) -> np.ndarray:
    """Return each triangle (m, 3, 3) cut into four at its edges' midpoints (4m, 3, 3)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    return np.concatenate([np.stack(t, axis=1) for t in
                           ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


def _held(pieces: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Return whether each triangle (p, 3, 3) lies in one sphere: its three corners in it.

    A sphere that holds a triangle holds its centroid (a sphere is convex), so only the
    spheres whose ball holds a centroid (a k-d tree over the centroids) are tried; the
    corners' distances are cdist's bit for bit.
    """
    from scipy.spatial import cKDTree
    near = cKDTree(pieces.mean(axis=1)).query_ball_point(centres, radii * (1 + 1e-9) + 1e-12)
    counts = np.fromiter(map(len, near), dtype=int, count=len(near))
    held = np.zeros(len(pieces), dtype=bool)
    if not counts.sum():
        return held
    piece = np.concatenate([np.asarray(found, dtype=int) for found in near])
    sphere = np.repeat(np.arange(len(centres)), counts)
    reach = np.sqrt(((pieces[piece] - centres[sphere][:, None]) ** 2).sum(axis=2))
    held[piece[(reach - radii[sphere][:, None]).max(axis=1) <= 0]] = True
    return held


def _contain_triangles(centres: np.ndarray, radii: np.ndarray,
                       triangles: np.ndarray) -> np.ndarray:
    """Return radii grown so that the spheres' union contains every triangle (m, 3, 3).

    A triangle lies in a sphere that holds its three corners (a sphere is convex); one
    that no sphere holds is cut into four, down to SUBDIVISIONS levels (or until MAX_PIECES
    are pending: a large mesh's long triangles), and a piece still unheld then grows the
    sphere that holds it with the least growth. Distances are taken in chunks, so memory
    stays bounded whatever the mesh.
    """
    from scipy.spatial.distance import cdist
    radii = radii.copy()
    pending = triangles
    chunk = max(1, 4_000_000 // (3 * len(centres)))
    for level in range(SUBDIVISIONS + 1):
        parts = [pending[start:start + chunk] for start in range(0, len(pending), chunk)]
        pending = np.concatenate([triangles[:0]] + [part[~_held(part, centres, radii)]
                                                    for part in parts])
        if not len(pending):
            break
        if level == SUBDIVISIONS or 4 * len(pending) > MAX_PIECES:
            least, growth = [], []
            for start in range(0, len(pending), chunk):
                part = pending[start:start + chunk]
                worst = (cdist(part.reshape(-1, 3), centres).reshape(len(part), 3, -1)
                         - radii).max(axis=1)  # (pieces, spheres): the farthest corner's excess
                least.append(worst.argmin(axis=1))
                growth.append(worst.min(axis=1))
            least, growth = np.concatenate(least), np.concatenate(growth)
            np.maximum.at(radii, least, radii[least] + growth + 1e-9)
            break
        pending = _quarters(pending)
    return radii


def cache_directory() -> Path:
    """Return where fits are kept: $DQ_PLANNER_CACHE, else the XDG cache's dq_planner."""
    if os.environ.get('DQ_PLANNER_CACHE'):
        return Path(os.environ['DQ_PLANNER_CACHE'])
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'dq_planner' / 'spheres'


def _digest(kind: str, arrays: tuple[np.ndarray, ...]) -> str:
    constants = (CACHE_VERSION, kind, HULL_OVERSHOOT, PITCH, MAX_CANDIDATES,
                 MAX_SURFACE_SAMPLES, SUBDIVISIONS, MAX_VOXELS, MAX_MARKS, MAX_PIECES,
                 CYLINDER_SIDES, SEED)
    digest = hashlib.sha256(repr(constants).encode())
    for array in arrays:
        digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
        digest.update(repr(array.shape).encode())
    return digest.hexdigest()


def cached_fit(kind: str, arrays: tuple[np.ndarray, ...],
               holds: Callable[[Spheres], bool] | None, fit: Callable[[], Spheres]) -> Spheres:
    """Return fit(), from the cache when it holds a fit of the same ``kind`` and arrays.

    A cached fit is used only if ``holds`` it (a cover: it still contains every triangle,
    the check the fit ends with, :func:`_covers`), or, with ``holds`` None (a check that
    would cost what the fit does), if its checksum (sha256 of its file's name and arrays)
    is that of its arrays: a damaged or foreign file is fitted again, never trusted. A
    cache that cannot be written is skipped. Fits made or checked in this process are
    kept in memory too (the MEMORY_FITS latest): a held object's is asked for at every
    scene built with it, and the file's check costs 1-60 ms.
    """
    digest = _digest(kind, arrays)
    with _memory_lock:
        if digest in _memory:
            _memory.move_to_end(digest)
            return _memory[digest]
    path = cache_directory() / f'{digest}.npz'
    fitted = _from_file(path, holds, digest)
    if fitted is None:
        fitted = fit()
        _to_file(path, fitted, digest)
    for array in (fitted.centres, fitted.radii):  # shared from now on
        array.setflags(write=False)
    with _memory_lock:
        _memory[digest] = fitted
        if len(_memory) > MEMORY_FITS:
            _memory.popitem(last=False)
    return fitted


def _from_file(path: Path, holds: Callable[[Spheres], bool] | None,
               digest: str) -> Spheres | None:
    """Return the fit kept at ``path`` if ``holds`` it (None: if its checksum is right)."""
    arrays = kept_arrays(path, digest, FIT_FIELDS, checked=holds is None)
    if arrays is None:
        return None
    fitted = Spheres(arrays['centres'], arrays['radii'], float(arrays['overshoot']))
    return fitted if holds is None or holds(fitted) else None


def _covers(triangles: np.ndarray) -> Callable[[Spheres], bool]:
    """Return whether a fit contains every triangle (m, 3, 3), as a fit's check."""
    return lambda fitted: np.array_equal(
        _contain_triangles(fitted.centres, fitted.radii, triangles), fitted.radii)


def _to_file(path: Path, fitted: Spheres, digest: str) -> None:
    """Keep a fit at ``path`` with its checksum (see :func:`keep_arrays`)."""
    keep_arrays(path, digest, {'centres': fitted.centres, 'radii': fitted.radii,
                               'overshoot': np.array(fitted.overshoot)})


def checksum(key: str, arrays: dict[str, np.ndarray]) -> str:
    """Return the sha256 of a kept file's key and every array it holds (by name)."""
    digest = hashlib.sha256(key.encode())
    for name in sorted(arrays):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(arrays[name]).tobytes())
        digest.update(repr(np.shape(arrays[name])).encode())
    return digest.hexdigest()


def kept_arrays(path: Path, key: str, names: tuple[str, ...],
                checked: bool = True) -> dict[str, np.ndarray] | None:
    """Return the arrays ``names`` kept at ``path``, None if unreadable.

    ``checked``: also None unless the file's checksum is that of ``key`` and the arrays.
    """
    try:
        with np.load(path) as kept:
            arrays = {name: kept[name] for name in names}
            check = str(kept['check']) if checked else ''
    except (OSError, KeyError, ValueError):
        return None
    return arrays if not checked or check == checksum(key, arrays) else None


def keep_arrays(path: Path, key: str, arrays: dict[str, np.ndarray]) -> None:
    """Write the arrays and their checksum (:func:`checksum`) to ``path`` at once.

    Written to a temporary file, then moved: a reader never sees half a file. A cache that
    cannot be written is skipped.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix='.npz', delete=False) as out:
            np.savez(out, check=checksum(key, arrays), **arrays)
        os.replace(out.name, path)
    except OSError:
        pass


def body_spheres(geometry: coal.CollisionGeometry, overshoot: float = OVERSHOOT,
                 concave: bool = False) -> Spheres:
    """Return spheres covering a coal shape, in the shape's frame (hull and mesh fits cached).

    ``concave``: the shape is a mesh that is not its own hull, covered by
    :func:`mesh_spheres` (its own volume) instead of through its hull.
    """
    if isinstance(geometry, coal.Sphere):
        return Spheres(np.zeros((1, 3)), np.array([geometry.radius]), 0.0)
    if isinstance(geometry, coal.Capsule):
        return capsule_spheres(geometry.radius, geometry.halfLength, overshoot)
    return _fitted(geometry, concave, HULL_OVERSHOOT)


def fine_spheres(geometry: coal.CollisionGeometry, concave: bool = False) -> Spheres | None:
    """Return a finer cover of a shape (FINE_OVERSHOOT), cached as body_spheres' fits.

    None for spheres and capsules: body_spheres' are within OVERSHOOT of them already.
    """
    if isinstance(geometry, coal.Sphere | coal.Capsule):
        return None
    return _fitted(geometry, concave, FINE_OVERSHOOT)


def _fitted(geometry: coal.CollisionGeometry, concave: bool, overshoot: float) -> Spheres:
    """Return the cached hull or mesh fit of a shape at ``overshoot`` (see body_spheres)."""
    points = shape_points(geometry)
    tag = '' if overshoot == HULL_OVERSHOOT else f'@{overshoot}'
    if isinstance(geometry, coal.Box | coal.Cylinder | coal.ConvexBase):
        return cached_fit('hull' + tag, (points,), _covers(_hull(points)[2]),
                          lambda: hull_spheres(points, overshoot))
    triangles = points[mesh_triangles(geometry)]
    if concave:
        return cached_fit('mesh' + tag, (triangles,), _covers(triangles),
                          lambda: mesh_spheres(geometry, overshoot))
    return cached_fit('hull' + tag, (points, triangles), _covers(triangles),
                      lambda: hull_spheres(points, overshoot, body=triangles))

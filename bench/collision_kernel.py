# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""What one collision check costs: the compiled kernel against coal's exact distances.

For each robot (the shipped capsule robots and example-robot-data's mesh robots), with no
obstacles and with 10 random boxes, balls and cylinders, over random configurations
within the limits: the kernel's bounds of every pair for one configuration and for a
batch of 64, which bounds of a batch of 64 are below 5 mm (``below_batch``; also without
the joint-space tables of self pairs two joints apart, interleaved with it), the same for
64 consecutive samples of a straight joint motion from each configuration, spaced as the
planner's motion and path checks space them (no link point moving more than 1 cm from one
to the next), by ``below_batch`` and by ``below_path`` (the planner's call: it skips
pairs for as many samples as their margin allows), ``CollisionScene.closest(q, within=5
mm)`` (the kernel, then coal only for the pairs it cannot clear), ``is_clear(q, 5 mm)``
(the sampling planner's yes or no: a mesh vertex close enough to an obstacle, or inside a
ball inside another link, proves a contact first; for concave meshes coal's collision
query with a margin, no distance; also without the vertex proofs, interleaved with it),
``clearance(q)`` (the exact smallest distance), and, as the baseline in the same run,
coal's exact distance of every pair (``pinocchio.computeDistances``). The bounds' quality
against coal on the same configurations: how much lower than the exact distance they are
for pairs closer than 0.1 m, and how often they are higher (never, if the spheres contain
the bodies); for self pairs also with the fine pass (each body's finer spheres,
``fine_bounds``, the larger of the two bounds), which closest and is_clear take before
coal.
Usage: python bench/collision_kernel.py [--configurations N]
"""

from __future__ import annotations

import argparse
import time

import coal
from common import ERD, Robot, ROOT, write_table
from dq_planner.collision import RobotGeometry
from dq_planner.joint_space import CHECK_MOTION
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
from dq_planner.sphere_fit import mesh_triangles
import numpy as np
import pinocchio as pin


ROBOTS = (
    (Robot('panda (shipped, meshes)', ROOT / 'urdf/panda.urdf', 'panda_link0',
           'panda_hand_tcp'), ROOT / 'urdf/panda.srdf'),
    (Robot('ur5e (shipped, capsules)', ROOT / 'urdf/ur5e.urdf', 'base_link', 'tool0'),
     ROOT / 'urdf/ur5e.srdf'),
    (Robot('panda (example-robot-data, meshes)', ERD / 'panda_description/urdf/panda.urdf',
           'panda_link0', 'panda_link8'), None),
    (Robot('xarm7 (example-robot-data, meshes)', ERD / 'xarm_description/urdf/xarm7.urdf',
           'link_base', 'link7'), None),
    (Robot('ur5 (example-robot-data, meshes)', ERD / 'ur_description/urdf/ur5_robot.urdf',
           'base_link', 'tool0'), None),
)
SAFETY = 0.005


# Passes over the configurations per timing, the fastest taken.
REPEATS = 5
# Interleaved measurements of below_batch with and without the tables.
TABLE_REPEATS = 5


def random_scene(rng: np.random.Generator, count: int) -> PlanningScene:
    """Boxes, balls and cylinders at random poses around the base (base frame)."""
    objects = []
    for i in range(count):
        shape = ('box', 'sphere', 'cylinder')[i % 3]
        dimensions = {'box': tuple(rng.uniform(0.02, 0.3, 3)),
                      'sphere': (rng.uniform(0.02, 0.1),),
                      'cylinder': (rng.uniform(0.05, 0.4), rng.uniform(0.02, 0.08))}[shape]
        orientation = rng.normal(size=4)
        objects.append(SceneObject(
            f'o{i}', Pose(tuple(rng.uniform([-0.7, -0.7, 0.0], [0.7, 0.7, 1.0])),
                          tuple(orientation / np.linalg.norm(orientation))),
            (Primitive(shape, dimensions),)))
    return PlanningScene(tuple(objects))


def per_call_us(function, items, repeats: int = REPEATS) -> float:
    """Return the mean wall time [us] of ``function(item)`` over the items.

    The fastest of ``repeats`` passes (as timeit does): what the code costs, with as
    little as can be of what else the machine was doing.
    """
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for item in items:
            function(item)
        best = min(best, time.perf_counter() - start)
    return best / len(items) * 1e6


def motions(scene, qs: np.ndarray, rng: np.random.Generator) -> list:
    """Return (samples (64, dof), closing speeds) of a straight motion from each of qs.

    A random joint direction, stepped so that no link point moves more than CHECK_MOTION
    from one sample to the next (by the motion rates, as path_is_clear steps).
    """
    found = []
    for q in qs:
        direction = rng.normal(size=len(q))
        step = direction * CHECK_MOTION / (np.abs(direction) @ scene.motion_rates)
        found.append((q + np.arange(64)[:, None] * step,
                      scene._pair_rates @ np.abs(step)))
    return found


def measure(geometry: RobotGeometry, scene_spec: PlanningScene, qs: np.ndarray,
            rng: np.random.Generator) -> list:
    """Return the row's timings and bound quality for one robot and scene."""
    scene = geometry.scene(scene_spec)
    kernel = scene.kernel
    batches = qs[:len(qs) // 64 * 64].reshape(-1, 64, qs.shape[1])
    along = motions(scene, qs[:len(batches)], rng)

    def exact(q):
        scene._place(q)
        pin.computeDistances(scene.geometry, scene.geometry_data)

    one = per_call_us(lambda q: kernel.bounds(q, SAFETY), qs)
    batch = per_call_us(lambda b: kernel.bounds_batch(b, SAFETY), batches)
    flags = per_call_us(lambda b: kernel.below_batch(b, SAFETY), batches)
    motion_flags = per_call_us(lambda m: kernel.below_batch(m[0], SAFETY), along)
    motion_path = per_call_us(lambda m: kernel.below_path(
        m[0], m[1], SAFETY, np.zeros(kernel.pair_count, dtype=np.intc)), along)
    closest = per_call_us(lambda q: scene.closest(q, within=SAFETY), qs)
    clear = per_call_us(lambda q: scene.is_clear(q, SAFETY), qs)
    unproven = geometry.scene(scene_spec)  # the same queries, no vertex proves a contact
    unproven.kernel.use_witnesses(np.zeros(len(unproven.geometry.geometryObjects) + 1),
                                  np.zeros((0, 3)))
    proving, not_proving = [], []
    for _ in range(TABLE_REPEATS):
        proving.append(per_call_us(lambda q: scene.is_clear(q, SAFETY), qs, 1))
        not_proving.append(per_call_us(lambda q: unproven.is_clear(q, SAFETY), qs, 1))
    clearance = per_call_us(scene.clearance, qs)
    coal_all = per_call_us(exact, qs[:100])
    untabled = geometry.scene(scene_spec).kernel  # the same kernel, without the tables
    untabled.use_tables([], [], [], [], [], [], [], [], [], 1.0)
    with_tables, without = [], []
    for _ in range(TABLE_REPEATS):  # interleaved: the machine's speed moves between them
        with_tables.append(per_call_us(lambda b: kernel.below_batch(b, SAFETY), batches, 1))
        without.append(per_call_us(lambda b: untabled.below_batch(b, SAFETY), batches, 1))
    below, fine_below, to_obstacles, above, enclosed = [], [], [], 0, 0
    obstacle_pair = np.arange(kernel.pair_count) >= len(geometry.self_pairs)
    solids = {i: np.asarray(o.geometry.vertices()).reshape(-1, 3)[mesh_triangles(o.geometry)]
              for i, o in enumerate(scene.geometry.geometryObjects)
              if isinstance(o.geometry, coal.BVHModelBase)}
    for q in qs[:100]:
        bounds = kernel.bounds(q)
        both = np.maximum(bounds, kernel.fine_bounds(q, range(kernel.pair_count), np.inf))
        exact(q)
        distances = np.array([r.min_distance for r in scene.geometry_data.distanceResults])
        separated = distances > 0
        inside = np.array([separated[k] and one_inside_other(scene, k, solids)
                           for k in range(len(distances))], dtype=bool)
        enclosed += int(inside.sum())
        separated &= ~inside
        above += int((both[separated] > distances[separated] + 1e-9).sum())
        near = separated & (distances < 0.1)
        below.append((distances - bounds)[near])
        fine_below.append((distances - both)[near & ~obstacle_pair])
        to_obstacles.append((distances - bounds)[near & obstacle_pair])
    below, to_obstacles = np.concatenate(below) * 1e3, np.concatenate(to_obstacles) * 1e3
    fine_below = np.concatenate(fine_below) * 1e3
    return [kernel.pair_count, len(geometry.pair_tables(kernel)), one, batch, flags,
            min(without), np.median(np.array(with_tables) / np.array(without)),
            motion_flags, motion_path, closest, clear, min(not_proving),
            np.median(np.array(proving) / np.array(not_proving)), clearance, coal_all,
            coal_all / closest, np.median(below), below.max(),
            to_obstacles.max() if len(to_obstacles) else np.nan,
            np.median(fine_below), fine_below.max(), above, enclosed]


def one_inside_other(scene, k: int, solids: dict) -> bool:
    """Return whether pair k's bodies overlap though their surfaces are apart.

    coal's distance between triangle meshes is between their surfaces: a body wholly
    inside another's closed mesh is reported separated. It is, when the witness point on
    one lies inside the other's mesh (winding number above 1/2, in the mesh's frame).
    """
    pair = scene.geometry.collisionPairs[k]
    result = scene.geometry_data.distanceResults[k]
    for body, point in ((pair.second, result.getNearestPoint1()),
                        (pair.first, result.getNearestPoint2())):
        if body in solids and winding_number(
                scene.geometry_data.oMg[body].actInv(np.asarray(point)), solids[body]) > 0.5:
            return True
    return False


def winding_number(point: np.ndarray, triangles: np.ndarray) -> float:
    """Return the generalised winding number of the triangles (m, 3, 3) at a point (3,)."""
    a, b, c = (triangles[:, i] - point for i in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    det = np.einsum('ij,ij->i', a, np.cross(b, c))
    dot = (la * lb * lc + np.einsum('ij,ij->i', a, b) * lc + np.einsum('ij,ij->i', b, c) * la
           + np.einsum('ij,ij->i', c, a) * lb)
    return abs(2 * np.arctan2(det, dot).sum()) / (4 * np.pi)


def main() -> None:
    """Measure every robot with and without obstacles and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--configurations', type=int, default=640)
    args = parser.parse_args()
    rows = []
    for robot, srdf in ROBOTS:
        chain = robot.chain()
        start = time.perf_counter()
        geometry = RobotGeometry(chain, srdf_xml=srdf.read_text() if srdf else '',
                                 package_dirs=[str(ERD.parent.parent)])
        build = time.perf_counter() - start
        spheres = sum(len(s.radii) for s in geometry.spheres)
        overshoot = max(s.overshoot for s in geometry.spheres) * 1e3
        fine = [f or s for f, s in zip(geometry.fine, geometry.spheres)]
        fine_spheres = sum(len(s.radii) for s in fine)
        fine_overshoot = max(s.overshoot for s in fine) * 1e3
        rng = np.random.default_rng(0)
        qs = np.array(chain.random_configuration(rng, args.configurations))
        for obstacles in (0, 10):
            rows.append([robot.name, len(geometry.names), spheres, overshoot, fine_spheres,
                         fine_overshoot, build, obstacles,
                         *measure(geometry, random_scene(rng, obstacles), qs, rng)])
    write_table(
        'collision_kernel', 'Collision checks: the compiled kernel against coal',
        ['robot', 'bodies', 'spheres', 'largest overshoot [mm]', 'fine spheres',
         'fine, largest overshoot [mm]', 'geometry built [s]',
         'obstacles', 'pairs', 'tables', 'kernel, 1 config [us]', 'kernel, batch of 64 [us]',
         'below 5 mm, batch of 64 [us]', 'the same without tables [us]',
         'with / without tables', 'below 5 mm, 64 along a motion [us]',
         'below_path, 64 along a motion [us]',
         'closest(q, 5 mm) [us]', 'is_clear(q, 5 mm) [us]',
         'is_clear without vertex proofs [us]', 'with / without vertex proofs',
         'clearance(q) [us]',
         'coal, every pair [us]',
         'coal / closest', 'bound below exact, p50 [mm]', 'bound below exact, max [mm]',
         'to obstacles, max [mm]', 'self, fine pass, below exact, p50 [mm]',
         'self, fine pass, below exact, max [mm]', 'bounds above exact', 'inside another'],
        rows,
        f'{args.configurations} random configurations per row (coal and the bound quality: '
        f'the first 100); each time is the fastest of {REPEATS} passes over them (as timeit '
        'takes it: the least disturbed by the rest of the machine). "Largest overshoot": '
        'how far a sphere reaches beyond its body '
        "(beyond a convex mesh's hull, beyond a concave mesh itself). \"Bound below exact\": "
        "coal's exact distance minus the kernel's bound, for separated pairs closer than "
        "0.1 m (a self pair adds both bodies' overshoots; \"to obstacles\": the "
        'robot-obstacle pairs, where the obstacle is exact; "fine pass": self pairs '
        "bounded by the larger of the first and the fine spheres' bounds, the fine spheres "
        'reaching up to the "fine" overshoot beyond their body). '
        '"Bounds above exact" counts separated pairs whose bound exceeds the exact distance '
        '(0 when the spheres contain the bodies). "Inside another": pairs coal reports '
        'separated (its mesh distance is between surfaces) though one body lies inside the '
        "other's closed mesh (the witness point's winding number): in collision, left "
        'out of the bound columns. "Geometry built": reading the URDF, '
        'fitting the spheres, choosing the pairs and making the tables (the node does this '
        'once at start-up). "Tables": self pairs two joints apart bounded by a joint-space '
        'table first (dq_planner/pair_tables.py); "without tables": the same scene\'s '
        f'kernel with none, measured interleaved with it ({TABLE_REPEATS} times each, the '
        'fastest; the ratio is the median of the paired ones); both give the same flags. '
        '"Without vertex proofs": is_clear of the same scene with no mesh vertex to prove a '
        'pair closer than the threshold before coal is asked (near an obstacle, or inside a '
        'ball inside another link), measured the same way; both give the same answers.')


if __name__ == '__main__':
    main()

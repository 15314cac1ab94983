# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The compiled collision kernel and its spheres, checked against independent models.

Forward kinematics against Pinocchio; the spheres' containment by points the test draws on
each body's own surface (capsule, box, mesh triangles); the kernel's bounds against the
tests' coal model (:mod:`scene_geometry`, yourdfpy's FK) on the shipped robots and against
coal's exact distances on mesh robots: never larger, and on the shipped robots within
15 mm of it.
"""

from collections import OrderedDict
import pickle

import coal
from conftest import ARMS, ERD, URDF_DIR
from dq_planner import collision_kernel, pair_tables, sphere_fit
from dq_planner.collision import EXACT_HOPE, RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.inner_balls import INNER_BALLS, inner_balls
from dq_planner.scene import PlanningScene, Pose, Primitive, SceneObject
from dq_planner.sphere_fit import body_spheres, OVERSHOOT
import numpy as np
import pinocchio as pin
import pytest
from scene_geometry import ArmGeometry, scene_obstacles
from test_collision import checked_pairs, SHIPPED
import trimesh


MESH_ARMS = ('erd_panda', 'erd_ur5')
# How much lower than the exact distance to an obstacle the shipped robots' bounds may be
# [m] (issue 22).
TIGHT = 0.015


@pytest.fixture(scope='module')
def geometries(chains):
    """Collision geometry of the shipped robots (with SRDFs) and of two mesh robots."""
    found = {name: RobotGeometry(chains[name], srdf_xml=(URDF_DIR / f'{name}.srdf').read_text())
             for name in SHIPPED}
    found.update({name: RobotGeometry(chains[name], package_dirs=[str(ERD.parent)])
                  for name in MESH_ARMS})
    return found


def random_scene(rng, count):
    """Boxes, balls and cylinders around the base: three of each, every pose random."""
    kinds = [('box', lambda: tuple(rng.uniform(0.02, 0.3, 3))),
             ('sphere', lambda: (rng.uniform(0.02, 0.1),)),
             ('cylinder', lambda: (rng.uniform(0.05, 0.4), rng.uniform(0.02, 0.08)))]
    objects = []
    for i, (shape, dimensions) in zip(range(count), kinds * count):
        x, y, z, w = pin.Quaternion(pin.exp3(rng.normal(size=3))).coeffs()
        objects.append(SceneObject(
            f'o{i}', Pose(tuple(rng.uniform((-0.7, -0.7, 0.0), (0.7, 0.7, 1.0))),
                          (float(w), float(x), float(y), float(z))),
            (Primitive(shape, dimensions()),)))
    return PlanningScene(tuple(objects))


@pytest.mark.parametrize('name', list(SHIPPED) + list(MESH_ARMS))
def test_joint_placements_match_pinocchio(geometries, name):
    scene = geometries[name].scene(PlanningScene())
    model, data = scene.model, scene.model.createData()
    chain = geometries[name].chain
    for q in chain.random_configuration(np.random.default_rng(1), 50):
        placements = scene.kernel.joint_placements(q)
        pin.forwardKinematics(model, data, chain.pinocchio_configuration(q))
        for j in range(model.njoints):
            assert placements[j, :, :3] == pytest.approx(data.oMi[j].rotation, abs=1e-12)
            assert placements[j, :, 3] == pytest.approx(data.oMi[j].translation, abs=1e-12)


def capsule_surface(shape, rng, count):
    """Points on a capsule's surface (its frame): cylinder wall and both caps."""
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    axis = rng.uniform(-shape.halfLength, shape.halfLength, count)
    wall = direction.copy()
    wall[:, 2] = 0.0
    wall /= np.maximum(np.linalg.norm(wall, axis=1, keepdims=True), 1e-12)
    points = shape.radius * wall + np.outer(axis, [0, 0, 1])
    cap = rng.random(count) < 0.3
    points[cap] = (shape.radius * direction[cap]
                   + np.outer(np.sign(direction[cap, 2]) * shape.halfLength, [0, 0, 1]))
    return points


def triangle_surface(vertices, triangles, rng, count):
    """Points uniform on the triangles (vertices (n, 3), triangles (m, 3) indices)."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    pick = rng.choice(len(a), count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return a[pick] + u[:, None] * (b - a)[pick] + v[:, None] * (c - a)[pick]


def surface_points(shape, rng, count=20000, mesh_of=None):
    """Points on the body's surface in its own frame, drawn by the test.

    A mesh is read by trimesh from the file of ``mesh_of`` (the Pinocchio object that
    loaded it; the product queries it as its hull).
    """
    if isinstance(shape, coal.Capsule):
        return capsule_surface(shape, rng, count)
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide)
        points = rng.uniform(-h, h, (count, 3))
        face = rng.integers(0, 3, count)
        points[np.arange(count), face] = np.where(rng.random(count) < 0.5, -1, 1) * h[face]
        return points
    mesh = trimesh.load(mesh_of.meshPath, force='mesh')
    vertices = np.asarray(mesh.vertices) * np.asarray(mesh_of.meshScale)
    triangles = np.asarray(mesh.faces)
    return np.vstack([vertices, triangle_surface(vertices, triangles, rng, count)])


@pytest.mark.parametrize('name', list(SHIPPED) + list(MESH_ARMS))
@pytest.mark.parametrize('level', ['spheres', 'fine'])
def test_spheres_contain_every_body(geometries, name, level):
    rng = np.random.default_rng(2)
    robot = geometries[name]
    for obj, fitted in zip(robot.geometry.geometryObjects, getattr(robot, level)):
        if fitted is None:  # no fine twin: the body's first spheres are close enough
            assert isinstance(obj.geometry, coal.Sphere | coal.Capsule)
            continue
        points = surface_points(obj.geometry, rng, mesh_of=obj)
        reach = np.linalg.norm(points[:, None] - fitted.centres[None], axis=2) - fitted.radii
        assert reach.min(axis=1).max() <= 1e-9, obj.name
        if isinstance(obj.geometry, coal.Capsule):  # a chain reaches at most OVERSHOOT out
            axial = np.clip(fitted.centres[:, 2], -obj.geometry.halfLength,
                            obj.geometry.halfLength)
            beyond = (np.linalg.norm(fitted.centres - np.outer(axial, [0, 0, 1]), axis=1)
                      + fitted.radii - obj.geometry.radius)
            assert beyond.max() <= OVERSHOOT + 1e-12, obj.name


@pytest.mark.parametrize('name', list(SHIPPED))
def test_bounds_are_below_and_near_the_independent_distance(geometries, name):
    joints = SHIPPED[name][0]
    rng = np.random.default_rng(4)
    scene_spec = random_scene(rng, 10)
    scene = geometries[name].scene(scene_spec)
    robot_pairs = len(geometries[name].self_pairs)
    arm, pairs = checked_pairs(name)
    obstacles = scene_obstacles(scene_spec)
    fixed = {link for link, obj in zip(geometries[name].links,
                                       geometries[name].geometry.geometryObjects)
             if obj.parentJoint == 0}  # the planner leaves the base to the world
    # Against a primitive (exact in the kernel) a bound is low by at most one body's
    # overshoot; between two bodies by both (on meshes, 2 x 10-13.5 mm).
    overshoot = max(spheres.overshoot for spheres in geometries[name].spheres)
    assert overshoot <= TIGHT
    near = 0
    for q in geometries[name].chain.random_configuration(rng, 150):
        bounds = scene.kernel.bounds(q)
        for ours, theirs, slack in (
                (bounds[:robot_pairs].min(), arm.self_clearance(joints, q, pairs), 2 * overshoot),
                (bounds[robot_pairs:].min(), arm.clearance(joints, q, obstacles, exclude=fixed),
                 TIGHT)):
            if theirs > 0:
                assert ours <= theirs + 1e-9
            if 0 < theirs < 0.1:
                near += 1
                assert ours >= theirs - slack
    assert near > 50  # the tight side was tried on close pairs


@pytest.mark.parametrize('name', list(SHIPPED))
def test_with_the_fine_pass_self_bounds_are_within_15_mm_of_the_independent_distance(
        geometries, name):
    # The fine twins (FINE_OVERSHOOT) bound the pairs the first spheres cannot clear: a
    # self pair then adds the two bodies' finer overshoots, within TIGHT (issue 22), where
    # the first spheres alone are up to 2 x 13.5 mm low. Bug tried: the fine pass bounded
    # by the first spheres again (every self-pair check here fails by 6-7 mm).
    joints = SHIPPED[name][0]
    rng = np.random.default_rng(14)
    geometry = geometries[name]
    scene = geometry.scene(PlanningScene())
    robot_pairs = len(geometry.self_pairs)
    arm, pairs = checked_pairs(name)
    near = 0
    for q in geometry.chain.random_configuration(rng, 150):
        bounds = np.maximum(scene.kernel.bounds(q), scene.kernel.fine_bounds(
            q, range(scene.pair_count), np.inf))[:robot_pairs]
        theirs = arm.self_clearance(joints, q, pairs)
        if theirs > 0:
            assert bounds.min() <= theirs + 1e-9
        if 0 < theirs < 0.1:
            near += 1
            assert bounds.min() >= theirs - TIGHT
    assert near > 10  # the tight side was tried on close pairs (UR5e: 13 of 150)


def smallest_sphere_distances(scene, sets, pairs) -> np.ndarray:
    """Return each pair's smallest distance between its bodies' spheres, less its padding.

    ``sets``: each robot body's spheres (its own frame), placed here by Pinocchio at the
    scene's last ``_place``; every pair of spheres measured, a primitive against each
    sphere by coal.
    """
    placed, request = {}, coal.DistanceRequest()
    for body, spheres in enumerate(sets):
        m = scene.geometry_data.oMg[body]
        placed[body] = (spheres.centres @ m.rotation.T + m.translation, spheres.radii)
    found = []
    for k in pairs:
        a, b = int(scene._pair_first[k]), int(scene._pair_second[k])
        centres, radii = placed[a]
        if b in placed:
            gaps = (np.linalg.norm(centres[:, None] - placed[b][0][None], axis=2)
                    - radii[:, None] - placed[b][1][None])
        else:
            where, shape = scene.geometry_data.oMg[b], scene.geometry.geometryObjects[b]
            gaps = [coal.distance(coal.Sphere(radius), coal.Transform3s(np.eye(3), centre),
                                  shape.geometry,
                                  coal.Transform3s(where.rotation, where.translation),
                                  request, coal.DistanceResult())
                    for centre, radius in zip(centres, radii)]
        found.append(float(np.min(gaps)) - scene._pad[k])
    return np.array(found)


@pytest.mark.parametrize('name', ['panda', 'erd_ur5'])
def test_a_fine_bound_is_its_smallest_fine_sphere_distance(geometries, name):
    # The fine twins' spheres placed here by Pinocchio, every pair of them (and every one
    # against each primitive, coal) measured; fine_bounds must find the same smallest
    # one, and bounds and below with ``fine`` clear what it clears. Bug tried: the twins'
    # bounding spheres placed once, not at every configuration (their pruning then skips
    # near spheres).
    rng = np.random.default_rng(15)
    geometry = geometries[name]
    scene = geometry.scene(random_scene(rng, 10))
    every = range(scene.pair_count)
    twins = [fine or first for first, fine in zip(geometry.spheres, geometry.fine)]
    for q in geometry.chain.random_configuration(rng, 12):
        scene._place(q)
        expected = smallest_sphere_distances(scene, twins, every)
        for cap in (0.005, 0.05):
            found = scene.kernel.fine_bounds(q, every, cap)
            apart = expected >= 0
            assert found[apart] == pytest.approx(np.minimum(expected, cap)[apart], abs=1e-9)
            assert np.all(found[~apart] < 0)
            # With fine, bounds and below leave a pair under the cap only if both passes do.
            first = scene.kernel.bounds(q, cap)
            both = np.where((first < cap) & (found >= cap), cap, first)
            assert np.array_equal(scene.kernel.bounds(q, cap, fine=True), both)
            assert scene.kernel.below(q, cap, fine=True) == np.flatnonzero(both < cap).tolist()
    with pytest.raises(IndexError):
        scene.kernel.fine_bounds(q, [scene.pair_count], 0.005)


@pytest.mark.parametrize('name', ['panda', 'erd_ur5'])
def test_is_clear_asks_coal_only_about_pairs_the_fine_pass_cannot_clear(geometries, name):
    # The fine pass is there to spare exact queries: a pair the first pass flags and the
    # fine twins clear must not reach coal, and the answer stays the exact one. Bug
    # tried: is_clear without the fine pass (the first check fails; 81 and 137 such pairs
    # here).
    rng = np.random.default_rng(16)
    geometry = geometries[name]
    scene = geometry.scene(random_scene(rng, 10))
    asked, spared, within = [], 0, 0.005
    exact_clear_by = scene._clear_by
    scene._clear_by = lambda k, threshold: asked.append(k) or exact_clear_by(k, threshold)
    for q in geometry.chain.random_configuration(rng, 300):
        asked.clear()
        kept = scene.kernel.below(q, within, fine=True)
        spared += len(set(scene.kernel.below(q, within)) - set(kept))
        clear = scene.is_clear(q, within)
        assert set(asked) <= set(kept)
        scene._place(q)
        exact = min(scene._distance(k).min_distance - scene._pad[k]
                    for k in range(scene.pair_count))
        assert clear == (exact >= within)
    assert spared > 20  # the first pass flagged pairs the fine one cleared


@pytest.mark.parametrize('name', MESH_ARMS)
def test_bounds_never_exceed_coal_on_mesh_robots(geometries, name):
    rng = np.random.default_rng(5)
    scene = geometries[name].scene(random_scene(rng, 10))
    for q in geometries[name].chain.random_configuration(rng, 40):
        bounds = np.maximum(scene.kernel.bounds(q), scene.kernel.fine_bounds(
            q, range(scene.pair_count), np.inf))  # with the fine pass
        scene._place(q)
        exact = np.array([scene._distance(k).min_distance for k in range(scene.pair_count)])
        separated = exact > 0
        assert np.all(bounds[separated] <= exact[separated] + 1e-9)


def test_a_batch_is_the_configurations_one_by_one(geometries):
    rng = np.random.default_rng(6)
    scene = geometries['panda'].scene(random_scene(rng, 10))
    qs = np.array(geometries['panda'].chain.random_configuration(rng, 64))
    for cap in (np.inf, 0.005):
        batch = scene.kernel.bounds_batch(qs, cap)
        assert batch == pytest.approx(np.array([scene.kernel.bounds(q, cap) for q in qs]))


def test_a_kernel_leaves_the_arrays_it_is_given_as_they_were():
    # The kernel reorders its spheres group by group; done in the caller's arrays, a
    # second kernel built from them regroups the first one's spheres under it. Bug tried:
    # the sphere centres taken without a copy (the arrays change; the first kernel's
    # bounds then miss the closest spheres).
    rng = np.random.default_rng(21)
    offsets = np.repeat([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]], 20, axis=0)
    centres = rng.uniform(-0.1, 0.1, (40, 3)) + offsets
    radii = rng.uniform(0.01, 0.04, 40)
    given = centres.copy(), radii.copy()
    bound = [collision_kernel.enclosing_sphere(centres[i:i + 20], radii[i:i + 20])
             for i in (0, 20)]
    eye = np.concatenate([np.eye(3).ravel(), np.zeros(3)])

    def kernel():
        return collision_kernel.SphereKernel(
            [0, 0], [eye, eye], [[0, 0, 1], [0, 1, 0]], [0, 0], [collision_kernel.SPHERES] * 2,
            [0, 1], [0, 20], [20, 40], [eye, eye], np.zeros((2, 3)),
            [c for c, _ in bound], [r for _, r in bound], centres, radii, [0], [1], [0.0])

    first = kernel()
    assert np.array_equal(centres, given[0]) and np.array_equal(radii, given[1])
    kernel()
    for q in rng.uniform(-np.pi, np.pi, (20, 1)):
        c, s = np.cos(q[0]), np.sin(q[0])
        moved = centres[20:] @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T  # about y
        gaps = (np.linalg.norm(centres[:20, None] - moved[None], axis=2)
                - radii[:20, None] - radii[None, 20:])
        assert first.bounds(q)[0] == pytest.approx(gaps.min(), abs=1e-12)


def test_a_kept_grouping_serves_only_the_same_spheres():
    # A body's grouping is kept by its spheres and reused by the next kernel with the
    # same ones (a robot's bodies in every new scene). Kernels made in turn from the same
    # centres with larger radii, and from the same radii with other centres, must each
    # bound as their own spheres do: two long bodies close together, where the groups'
    # bounding spheres prune most pairs. Bugs tried: the grouping kept by the centres
    # alone (the second kernel's bound 14 mm too high), and by the number of spheres
    # alone (up to 0.1 m).
    rng = np.random.default_rng(22)
    eye = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    centres = rng.uniform((-0.5, -0.02, -0.02), (0.5, 0.02, 0.02), (120, 3))
    centres[60:, 2] += 0.15
    radii = rng.uniform(0.01, 0.03, 120)
    for c, r in ((centres, radii * 0.3), (centres, radii), (centres * 1.3, radii)):
        bound = [collision_kernel.enclosing_sphere(c[i:i + 60], r[i:i + 60]) for i in (0, 60)]
        kernel = collision_kernel.SphereKernel(
            [0, 0], [eye, eye], [[0, 0, 1], [0, 1, 0]], [0, 0], [collision_kernel.SPHERES] * 2,
            [0, 1], [0, 60], [60, 120], [eye, eye], np.zeros((2, 3)),
            [m for m, _ in bound], [b for _, b in bound], c, r, [0], [1], [0.0])
        for q in rng.uniform(-0.5, 0.5, (20, 1)):
            cos, sin = np.cos(q[0]), np.sin(q[0])
            moved = c[60:] @ np.array([[cos, 0, sin], [0, 1, 0], [-sin, 0, cos]]).T  # about y
            gaps = (np.linalg.norm(c[:60, None] - moved[None], axis=2)
                    - r[:60, None] - r[None, 60:])
            assert kernel.bounds(q)[0] == pytest.approx(gaps.min(), abs=1e-12)


@pytest.mark.parametrize('name', list(SHIPPED) + list(MESH_ARMS))
def test_below_is_the_bounds_under_the_cap_and_misses_no_closer_pair(geometries, name):
    # below stops a pair's sphere loops at the first distance under the cap, and places a
    # group's spheres only when a pair reaches them. Bug tried: a group's spheres not
    # placed before the primitive loop (stale positions from the configuration before:
    # flags differ, and the bounds tests above fail).
    rng = np.random.default_rng(7)
    scene = geometries[name].scene(random_scene(rng, 10))
    qs = np.array(geometries[name].chain.random_configuration(rng, 64))
    for cap in (0.0, 0.005, 0.05):
        below = scene.kernel.below_batch(qs, cap)
        assert np.array_equal(below, scene.kernel.bounds_batch(qs, cap) < cap)
        assert scene.kernel.below(qs[3], cap) == np.flatnonzero(below[3]).tolist()
        assert scene.kernel.below(list(qs[3]), cap) == scene.kernel.below(qs[3], cap)
        for q, flags in zip(qs[:16], below):
            scene._place(q)
            exact = np.array([scene._distance(k).min_distance - scene._pad[k]
                              for k in range(scene.pair_count)])
            assert np.all(flags[exact < cap]), (cap, np.flatnonzero(~flags & (exact < cap)))
    assert 0 < below.mean() < 1


@pytest.mark.parametrize('name', ['panda', 'erd_ur5'])
def test_a_path_flags_every_pair_closer_than_the_cap_at_every_sample(geometries, name):
    # below_path skips a pair for as many samples as its bounding spheres' margin (or its
    # spheres' margin) allows at its closing speed; on real robots among obstacles, every
    # pair whose exact distance (coal, every sample) is under the cap must still be flagged
    # there, in one call and in pieces. Random paths close in slower than the rates allow:
    # test_collision's carriage is the sharp case (a halved closing speed passes here).
    rng = np.random.default_rng(12)
    geometry = geometries[name]
    scene = geometry.scene(random_scene(rng, 10))
    chain, cap = geometry.chain, 0.01
    missed = near = 0
    for a, b in zip(*[chain.random_configuration(rng, 12) for _ in range(2)]):
        count = 60
        samples = a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)
        closing = scene._pair_rates @ np.abs((b - a) / (count - 1))
        due = np.zeros(scene.pair_count, dtype=np.intc)
        flags = scene.kernel.below_path(samples, closing, cap, due)
        due = np.zeros(scene.pair_count, dtype=np.intc)
        pieces = np.vstack([scene.kernel.below_path(samples[i:i + 16], closing, cap, due)
                            for i in range(0, count, 16)])
        assert np.array_equal(pieces, flags)
        assert not np.any(flags & ~scene.kernel.below_batch(samples, cap))
        near += int(flags.any(axis=1).sum())
        for q, flagged in zip(samples, flags):
            scene._place(q)
            exact = np.array([scene._distance(k).min_distance - scene._pad[k]
                              for k in range(scene.pair_count)])
            missed += int((~flagged & (exact < cap)).sum())
    assert missed == 0
    assert near > 100  # samples with a pair under the cap: the paths come close


@pytest.mark.parametrize('name', ['panda', 'erd_ur5'])
def test_a_bound_is_its_smallest_sphere_distance_found_without_pruning(geometries, name):
    # Every pair of spheres (every sphere and primitive: coal, 8 configurations) measured
    # here, placed by Pinocchio; the kernel's groups and early exits must find the same
    # smallest one. Bug tried: the sphere-against-group test with its own group's radius
    # (every other test here passed; one pair in 300 configurations was 7.3 mm too high).
    rng = np.random.default_rng(8)
    geometry = geometries[name]
    scene = geometry.scene(random_scene(rng, 10))
    cap = 0.05
    for n, q in enumerate(geometry.chain.random_configuration(rng, 300)):
        scene._place(q)
        pairs = scene.pair_count if n < 8 else len(geometry.self_pairs)  # coal: 8 only
        expected = np.minimum(smallest_sphere_distances(scene, geometry.spheres, range(pairs)),
                              cap)
        bounds = scene.kernel.bounds(q, cap)[:pairs]
        apart = expected >= 0  # a penetration's depth is not searched for (closest's note)
        assert bounds[apart] == pytest.approx(expected[apart], abs=1e-9)
        assert np.all(bounds[~apart] < 0) and np.all(bounds[~apart] >= expected[~apart] - 1e-9)


def cell_configurations(geometry, table, rng, count):
    """Yield (cell, q): q random but for the table's two joints, at a corner or anywhere
    in a random cell whose bound is neither none nor the top (where a bound is sharp), any
    cell of a table without such."""
    sharp = np.argwhere((table.codes > 0) & (table.codes < 255))
    if not len(sharp):
        sharp = np.argwhere(table.codes >= 0)
    for i, j in sharp[rng.integers(len(sharp), size=count)]:
        q = geometry.chain.random_configuration(rng, 1)[0]
        at = rng.choice([1e-6, 1.0 - 1e-6, rng.uniform()], size=2)  # corners, within a cell
        for n, (joint, index) in enumerate(zip(table.joints, (i, j))):
            q[joint - 1] = table.low[n] + (index + at[n]) * table.step[n]
        yield (i, j), q


@pytest.mark.parametrize('name', ['panda', 'erd_panda', 'erd_ur5'])
def test_a_table_bounds_its_pair_anywhere_in_its_cells(geometries, name):
    # Every pair of spheres measured here (placed by Pinocchio), at the corners and inside
    # cells of every table, other joints random: a cell's bound must not exceed the pair's
    # smallest sphere distance anywhere in it (the coarse spheres, and the fine twins for
    # the fine table). Bug tried: the cells' motion not taken off their centre's distance
    # (then 1.5-3 mm too high at corners).
    rng = np.random.default_rng(21)
    geometry = geometries[name]
    scene = geometry.scene(PlanningScene())
    tables = geometry.pair_tables(scene.kernel)
    assert tables, 'the robot has pairs two joints apart'
    twins = [fine or first for first, fine in zip(geometry.spheres, geometry.fine)]
    checked = 0
    for table in tables:
        assert geometry.fixed[geometry.self_pairs[table.pair][0]]
        assert geometry.fixed[geometry.self_pairs[table.pair][1]]
        for (i, j), q in cell_configurations(geometry, table, rng, 120):
            scene._place(q)
            pad = scene._pad[table.pair]
            for sets, codes, fine in ((geometry.spheres, table.codes, False),
                                      (twins, table.fine_codes, True)):
                found = scene.kernel.table_bounds(q, fine)[table.pair]
                assert found == (codes[i, j] * pair_tables.UNIT if codes[i, j] else -np.inf)
                smallest = smallest_sphere_distances(scene, sets, [table.pair])[0] + pad
                assert found <= smallest + 1e-12
                checked += 1
    assert checked >= 480
    q = geometry.chain.upper + 0.01  # off every grid: no bound
    assert np.all(scene.kernel.table_bounds(q) == -np.inf)


@pytest.mark.parametrize('name', ['panda', 'erd_panda', 'erd_ur5', 'padded panda'])
def test_tables_change_no_bound_and_no_flag(geometries, chains, name):
    # The same scene's kernel with and without its tables (fingers half open, objects
    # around): every bound, with and without the fine pass, every below, batch and path
    # flag must be the same; also with 1 cm of padding (tables hold distances before it).
    # Bugs tried: a table compared with the cap, not the cap and the pair's padding (the
    # padded Panda's flags then go missing); a table clearing its pair 3 mm early.
    rng = np.random.default_rng(22)
    geometry = (geometries[name] if name in geometries else RobotGeometry(
        chains['panda'], CollisionConfig(padding=0.01),
        srdf_xml=(URDF_DIR / 'panda.srdf').read_text()))
    outside = tuple((j.name, (j.lower + j.upper) / 2) for j in geometry.chain.outside_joints)
    objects = random_scene(rng, 10)
    tabled = geometry.scene(PlanningScene(objects.objects, outside))
    plain = geometry.scene(PlanningScene(objects.objects, outside))
    plain.kernel.use_tables([], [], [], [], [], [], [], [], [], 1.0)
    assert np.any(tabled.kernel.table_bounds(geometry.chain.random_configuration(rng, 1)[0])
                  > -np.inf) or name == 'erd_ur5'
    qs = np.array(geometry.chain.random_configuration(rng, 256))
    for cap in (0.005, 0.0155, 0.05):
        for q in qs[:64]:
            for fine in (False, True):
                assert np.array_equal(tabled.kernel.bounds(q, cap, fine),
                                      plain.kernel.bounds(q, cap, fine))
                assert tabled.kernel.below(q, cap, fine) == plain.kernel.below(q, cap, fine)
        assert np.array_equal(tabled.kernel.below_batch(qs, cap),
                              plain.kernel.below_batch(qs, cap))
        for a, b in zip(qs[:8], qs[8:16]):
            samples = a + np.linspace(0.0, 1.0, 40)[:, None] * (b - a)
            closing = tabled._pair_rates @ np.abs((b - a) / 39)
            flags = [kernel.below_path(samples, closing, cap,
                                       np.zeros(kernel.pair_count, dtype=np.intc))
                     for kernel in (tabled.kernel, plain.kernel)]
            assert np.array_equal(*flags)


def test_tables_travel_with_the_geometry(geometries):
    # A pickled geometry (as the node and the core server get it) brings its tables along.
    geometry = geometries['panda']
    copied = pickle.loads(pickle.dumps(geometry))
    assert [t.pair for t in copied._tables] == [t.pair for t in geometry._tables]
    for mine, theirs in zip(geometry._tables, copied._tables):
        assert np.array_equal(mine.codes, theirs.codes)
        assert np.array_equal(mine.fine_codes, theirs.fine_codes)


def even_directions(count: int) -> np.ndarray:
    """Return ``count`` unit vectors (count, 3) spread evenly (a Fibonacci sphere)."""
    turns = np.pi * (3 - np.sqrt(5)) * np.arange(count)
    z = 1 - 2 * (np.arange(count) + 0.5) / count
    return np.column_stack((np.sqrt(1 - z ** 2) * np.cos(turns),
                            np.sqrt(1 - z ** 2) * np.sin(turns), z))


def distances_to(mesh: coal.BVHModelOBBRSS, points: np.ndarray) -> np.ndarray:
    """Return coal's distance [m] of each point (n, 3) to the mesh's triangles."""
    probe, request = coal.Sphere(1e-9), coal.DistanceRequest()
    return np.array([coal.distance(mesh, coal.Transform3s(), probe,
                                   coal.Transform3s(np.eye(3), point), request,
                                   coal.DistanceResult()) for point in points])


def coal_mesh(vertices: np.ndarray, faces: np.ndarray) -> coal.BVHModelOBBRSS:
    """Return coal's triangle mesh of the vertices (n, 3) and faces (m, 3)."""
    points, triangles = coal.StdVec_Vec3s(), coal.StdVec_Triangle()
    for point in vertices:
        points.append(point)
    for a, b, c in faces:
        triangles.append(coal.Triangle(int(a), int(b), int(c)))
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addSubModel(points, triangles)
    model.endModel()
    return model


def winding_numbers(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Return the generalised winding number (Jacobson et al. 2013) of a mesh at points."""
    found = []
    for chunk in np.array_split(points, max(1, len(points) // 200)):
        a, b, c = (vertices[faces[:, i]][None] - chunk[:, None] for i in range(3))
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum('pij,pij->pi', a, np.cross(b, c))
        dot = (la * lb * lc + np.einsum('pij,pij->pi', a, b) * lc
               + np.einsum('pij,pij->pi', b, c) * la + np.einsum('pij,pij->pi', c, a) * lb)
        found.append(np.abs(2 * np.arctan2(det, dot).sum(axis=1)) / (4 * np.pi))
    return np.concatenate(found)


def test_concave_meshes_spheres_reach_at_most_their_overshoot_beyond_the_mesh(geometries):
    # example-robot-data's UR5: every link a concave mesh, covered by spheres fitted to the
    # mesh's own volume. Independently (the mesh file by trimesh, inside by its winding
    # number, distance by a coal mesh the test builds), points on each sphere that lie
    # outside the mesh are within the fit's stated overshoot of it, and the obstacle pairs'
    # bounds are within it of coal's distance. Bugs tried (each fails the first check):
    # the spheres fitted through the hull (20.4 mm beyond the mesh, 12.1 stated); the shell's
    # voxels kept as centres (28.1 beyond, 12.3 stated); depths twice the distance to the
    # surface (21.2 beyond, 12.5 stated).
    robot = geometries['erd_ur5']
    directions = even_directions(48)
    concave = 0
    for obj, fitted, hull in zip(robot.geometry.geometryObjects, robot.spheres, robot.hulls):
        if hull is None or hull[1]:
            continue
        concave += 1
        mesh = trimesh.load(obj.meshPath, force='mesh')
        vertices = np.asarray(mesh.vertices) * np.asarray(obj.meshScale)
        faces = np.asarray(mesh.faces)
        points = (fitted.centres[:, None]
                  + fitted.radii[:, None, None] * directions).reshape(-1, 3)
        outside = points[winding_numbers(points, vertices, faces) < 0.5]
        beyond = distances_to(coal_mesh(vertices, faces), outside)
        assert beyond.max() <= fitted.overshoot + 1e-6, obj.name
        assert fitted.overshoot <= 0.02, obj.name
    assert concave == 7
    rng = np.random.default_rng(8)
    scene = robot.scene(random_scene(rng, 10))
    overshoot = max(spheres.overshoot for spheres in robot.spheres)
    near = 0
    for q in robot.chain.random_configuration(rng, 60):
        bounds = scene.kernel.bounds(q)
        scene._place(q)
        for k in range(len(robot.self_pairs), scene.pair_count):
            exact = scene._distance(k).min_distance
            if 0 < exact < 0.1:
                near += 1
                assert bounds[k] >= exact - overshoot - 1e-9, (q, k)
    assert near > 20


def test_balls_inside_a_concave_mesh_lie_inside_it(geometries):
    # The balls that prove a contact must lie inside their mesh, judged independently:
    # the mesh file by trimesh, points over each ball's surface inside by their winding
    # number and at least their depth from a coal mesh the test builds; on
    # example-robot-data's UR5 and on a hollow box, whose closed cavity the voxel grid
    # fills as solid. Bugs tried: the centres' winding number not checked (the box's
    # cavity gets balls; the UR5's balls stay inside), radii a voxel larger than the
    # centre's distance (points outside the UR5's base).
    robot = geometries['erd_ur5']  # every link a concave mesh
    bodies = []  # (name, vertices, faces, balls)
    for obj, inner, hull in zip(robot.geometry.geometryObjects, robot.inner, robot.hulls):
        if hull is None or hull[1]:
            assert inner is None, obj.name  # a convex body is its hull: asked by GJK
            continue
        mesh = trimesh.load(obj.meshPath, force='mesh')
        bodies.append((obj.name, np.asarray(mesh.vertices) * np.asarray(obj.meshScale),
                       np.asarray(mesh.faces), inner))
    outer, cavity = trimesh.creation.box((0.1, 0.1, 0.1)), trimesh.creation.box((0.06,) * 3)
    vertices = np.vstack([outer.vertices, cavity.vertices])
    faces = np.vstack([outer.faces, cavity.faces[:, ::-1] + len(outer.vertices)])
    hollow = inner_balls(coal_mesh(vertices, faces))
    bodies.append(('hollow box', vertices, faces, hollow))
    directions = even_directions(48)
    balls = 0
    for name, vertices, faces, inner in bodies:
        assert 0 < len(inner.radii) <= INNER_BALLS and np.all(np.diff(inner.radii) <= 0), name
        points = (inner.centres[:, None] + inner.radii[:, None, None] * directions * 0.999
                  ).reshape(-1, 3)
        assert np.all(winding_numbers(points, vertices, faces) > 0.5), name
        assert np.all(winding_numbers(inner.centres, vertices, faces) > 0.5), name
        depth = distances_to(coal_mesh(vertices, faces), inner.centres)
        assert np.all(depth >= inner.radii - 1e-9), name
        balls += len(inner.radii)
    assert balls >= 100


def test_kept_inner_balls_are_made_again_once_damaged(tmp_path, monkeypatch):
    # Balls read back from the cache are checked inside their mesh first: a ball grown
    # in the file would prove contacts that are not. Bug tried: the file trusted as read.
    monkeypatch.setenv('DQ_PLANNER_CACHE', str(tmp_path))
    monkeypatch.setattr(sphere_fit, '_memory', OrderedDict())
    outer, cavity = trimesh.creation.box((0.1, 0.1, 0.1)), trimesh.creation.box((0.06,) * 3)
    vertices = np.vstack([outer.vertices, cavity.vertices])
    faces = np.vstack([outer.faces, cavity.faces[:, ::-1] + len(outer.vertices)])
    mesh = coal_mesh(vertices, faces)
    made = inner_balls(mesh)
    (kept,) = tmp_path.glob('*.npz')
    with np.load(kept) as held:  # the radii doubled, the checksum left as it was
        check = held['check']
    np.savez(kept, centres=made.centres, radii=made.radii * 2, overshoot=0.0, check=check)
    monkeypatch.setattr(sphere_fit, '_memory', OrderedDict())  # a new process
    again = inner_balls(mesh)
    assert np.array_equal(again.radii, made.radii)
    assert np.all(distances_to(coal_mesh(vertices, faces), again.centres) >= again.radii - 1e-9)


def test_concave_meshes_answer_exactly_though_their_hulls_answer_first(chains):
    # example-robot-data's UR5: its links concave meshes, whose hulls answer first and
    # only clears a pair by a threshold; every answer must be that of the triangles, by the
    # tests' own coal model (the URDF's meshes, yourdfpy's FK), and the dampers (which
    # steer by the hulls) never report more than the exact clearance. Bugs tried: the
    # hull's distance taken whenever a pair has one (closest 23.6 mm short), and a hull
    # trusted 1 cm below the threshold (is_clear refuses a configuration clear by 22 mm).
    name = 'erd_ur5'
    chain = chains[name]
    geometry = RobotGeometry(chain, CollisionConfig(self_collision=False),
                             package_dirs=[str(ERD.parent)])
    assert sum(hull is not None and not hull[1] for hull in geometry.hulls) >= 7  # concave
    rng = np.random.default_rng(21)
    spec = random_scene(rng, 10)
    scene = geometry.scene(spec)
    arm = ArmGeometry(ARMS[name][0], ARMS[name][1], package_dirs=[str(ERD.parent)])
    obstacles = scene_obstacles(spec)
    config = CollisionConfig()
    exact = []
    for q in chain.random_configuration(rng, 40):
        clearance = arm.clearance(chain.joint_names, q, obstacles)
        exact.append(clearance)
        if clearance > 0:  # a penetration's depth is not searched for
            assert scene.clearance(q) == pytest.approx(clearance, abs=1e-6)
        for within in (0.0, 0.005, 0.05):
            if abs(clearance - within) > 1e-6:
                assert scene.is_clear(q, within) == (clearance >= within), (within, clearance)
        _, _, closest = scene.damper_rows(q, config)
        if closest is not None:
            assert closest.clearance <= clearance + 1e-6
    exact = np.array(exact)
    assert np.any(exact < 0.0) and np.any((exact > 0.005) & (exact < 0.05))  # both kinds


def test_concave_meshes_first_contact_is_the_first_sample_closer(chains):
    # On concave meshes a path's check asks coal's margin query whether a flagged pair is
    # clear by a few samples' closing (and then skips them) before any distance, and
    # is_clear asks it only whether the pair keeps the threshold: both must give the
    # answers of the tests' own coal model at every sample, and what the check learns of a
    # pair must be a lower bound of its clearance. Bugs tried: the margin query's answer
    # taken as 1 cm more than it asked (a bound 3.3 mm above the clearance), and is_clear's
    # margin halved (configurations 3-5 mm from a box called clear). A pair the hoped-for
    # margin cannot clear is decided by a margin query at the threshold, not by the
    # triangles' distance (0.2-1 ms). Bugs tried: that query's "closer" taken as clear
    # (contacts missed), the distance asked instead (the search asks it), the hoped-for
    # margin unbounded (a 0.22 m margin asked).
    name = 'erd_ur5'
    chain = chains[name]
    geometry = RobotGeometry(chain, CollisionConfig(self_collision=False),
                             package_dirs=[str(ERD.parent)])
    boxes = tuple(SceneObject(f'box{i}', Pose(centre), (Primitive('box', size),))
                  for i, (centre, size) in enumerate((((0.4, 0.1, 0.3), (0.1, 0.5, 0.1)),
                                                      ((-0.1, 0.45, 0.5), (0.3, 0.1, 0.3)),
                                                      ((0.0, -0.4, 0.2), (0.2, 0.2, 0.2)))))
    spec = PlanningScene(boxes)
    scene = geometry.scene(spec)
    arm = ArmGeometry(ARMS[name][0], ARMS[name][1], package_dirs=[str(ERD.parent)])
    obstacles = scene_obstacles(spec)
    fixed = {link for link, obj in zip(geometry.links, geometry.geometry.geometryObjects)
             if obj.parentJoint == 0}
    rng = np.random.default_rng(31)
    found, near = 0, 0
    for _ in range(8):
        a, b = chain.random_configuration(rng, 2)
        samples = a + (b - a) * np.linspace(0.0, 1.0, 200)[:, None]
        exact = np.array([arm.clearance(chain.joint_names, q, obstacles, exclude=fixed)
                          for q in samples])
        for within in (0.005, 0.03):
            expected = next((i for i, c in enumerate(exact) if c < within), None)
            steps = np.abs(np.diff(samples, axis=0)).max(axis=0)
            got = scene.first_contact(samples, steps, within)
            assert (None if got is None else got[0]) == expected, within
            found += got is not None
            # The search itself decides by margin queries: no triangles' distance, and no
            # margin beyond EXACT_HOPE past the threshold (wider ones cost milliseconds).
            asked, margins = [], []
            distance, margin_query = scene._distance, scene._within
            scene._distance = lambda k: asked.append(k) or distance(k)
            scene._within = lambda k, m: margins.append(m) or margin_query(k, m)
            assert scene.first_closer(samples, steps, within) == expected
            del scene._distance, scene._within
            assert not asked, asked
            assert max(margins, default=0.0) <= within + EXACT_HOPE + 1e-12, max(margins)
            for q, c in zip(samples, exact):
                if abs(c - within) > 1e-6:
                    assert scene.is_clear(q, within) == (c >= within), (within, c)
                near += 0 < c - within < 0.01 or 0 < within - c < 0.01
                # What a path's check learns of each pair is a lower bound of its clearance,
                # below the threshold exactly when the clearance is.
                learnt = scene.kernel.bounds(q)
                ahead = learnt.copy()
                scene._place(q)
                for k in np.flatnonzero(learnt < within + 0.02):
                    learnt[k] = scene._at_least(k, within, within + 0.02)
                    ahead[k] = scene._clear_ahead(k, within, within + 0.02)
                assert learnt.min() <= c + 1e-9 and ahead.min() <= c + 1e-9, (within, c)
                if abs(c - within) > 1e-6:
                    assert (ahead.min() >= within) == (c >= within), (within, c)
    assert found >= 4 and near >= 20  # contacts met, and clearances near each threshold


def coal_queries(scene) -> list:
    """Return the list into which every coal query of ``scene`` appends its arguments."""
    asked = []
    for method in ('_within', '_hull_distance', '_distance'):
        original = getattr(scene, method)
        setattr(scene, method, lambda *a, original=original: asked.append(a) or original(*a))
    return asked


@pytest.mark.parametrize('name', ['erd_ur5', 'panda'])
def test_a_vertex_proves_a_contact_only_where_the_mesh_is_that_close(chains, name):
    # A mesh's vertices lie on it: one closer than a margin to an obstacle proves the pair
    # that close, and is_clear and a path's check refuse on that proof before any coal
    # query. Judged pair by pair against the tests' own coal model (the URDF's meshes,
    # yourdfpy's FK) on example-robot-data's UR5 (concave meshes, whose coal queries cost
    # 0.1-0.3 ms) and on the shipped Panda (its hand and fingers away from their joint's
    # frame, the fingers half open), with padding, so the margin is the threshold plus the
    # padding. Bugs tried: the vertices left in the mesh's frame, not its joint's (on the
    # Panda a pair 69 mm from a box proven within 15 mm; the UR5's meshes sit in their
    # joints' frames: not caught there), the
    # padding added twice (proofs of pairs clear by up to 1 cm); and the proofs dropped
    # (no query saved).
    chain = chains[name]
    config = CollisionConfig(self_collision=False, padding=0.01)
    geometry = RobotGeometry(chain, config, package_dirs=[str(ERD.parent)])
    rng = np.random.default_rng(41)
    fingers = (('panda_finger_joint1', 0.02),) if name == 'panda' else ()
    spec = PlanningScene(random_scene(rng, 10).objects, fingers)
    scene = geometry.scene(spec)
    arm = ArmGeometry(ARMS[name][0], ARMS[name][1], dict(fingers),
                      package_dirs=[str(ERD.parent)])
    obstacles = dict(zip((f"'{o.name}'" for o in spec.objects), scene_obstacles(spec)))
    request, proven, contacts, pairs = coal.DistanceRequest(), 0, 0, 0
    for q in chain.random_configuration(rng, 80):
        shapes = arm.placed(chain.joint_names, q)
        for k in range(scene.pair_count):
            link = geometry.links[scene._pair_first[k]]
            if scene.robot.surfaces[scene._pair_first[k]] is None:
                continue
            obstacle, where = obstacles[scene.names[scene._pair_second[k]]]
            exact = np.inf
            for shape_link, shape, pose in shapes:
                if shape_link == link:
                    result = coal.DistanceResult()
                    coal.distance(shape, coal.Transform3s(pose[:3, :3], pose[:3, 3]),
                                  obstacle, coal.Transform3s(where[:3, :3], where[:3, 3]),
                                  request, result)
                    exact = min(exact, result.min_distance)
            pairs += 1
            for within in (0.005, 0.03):
                if scene._proven_closer(k, q, within):
                    assert exact - config.padding < within, (k, exact, within)
                    proven += exact < 0
            contacts += exact < 0
    assert pairs > 2000 and contacts >= 10
    assert proven >= 0.8 * 2 * contacts  # most penetrations are proven at both margins

    bare = geometry.scene(spec)
    bare.kernel.use_witnesses(np.zeros(len(bare.geometry.geometryObjects) + 1), np.zeros((0, 3)))
    with_vertices, without = coal_queries(scene), coal_queries(bare)
    for q in chain.random_configuration(rng, 100):
        assert scene.is_clear(q, 0.005) == bare.is_clear(q, 0.005)
    for _ in range(10):
        a, b = chain.random_configuration(rng, 2)
        samples = a + (b - a) * np.linspace(0.0, 1.0, 64)[:, None]
        steps = np.abs(np.diff(samples, axis=0)).max(axis=0)
        expected = bare.first_closer(samples, steps, 0.005)
        assert scene.first_closer(samples, steps, 0.005) == expected
    assert len(with_vertices) < 0.5 * len(without), (len(with_vertices), len(without))


def overlapping(shape_a, pose_a, shape_b, pose_b, meshes) -> bool:
    """Return whether two placed shapes (4x4 poses) overlap.

    Their surfaces meet (coal), or a vertex of one lies inside the other's closed mesh (the
    winding number; ``meshes``: mesh shape -> (vertices, faces) in its frame).
    """
    result = coal.DistanceResult()
    coal.distance(shape_a, coal.Transform3s(pose_a[:3, :3], pose_a[:3, 3]), shape_b,
                  coal.Transform3s(pose_b[:3, :3], pose_b[:3, 3]), coal.DistanceRequest(),
                  result)
    if result.min_distance <= 1e-9:
        return True
    for (x, pose_x), (y, pose_y) in (((shape_a, pose_a), (shape_b, pose_b)),
                                     ((shape_b, pose_b), (shape_a, pose_a))):
        if x not in meshes or y not in meshes:
            continue
        vertices = meshes[x][0] @ pose_x[:3, :3].T + pose_x[:3, 3]
        local = (vertices - pose_y[:3, 3]) @ pose_y[:3, :3]
        if np.any(winding_numbers(local, *meshes[y]) > 0.5):
            return True
    return False


def test_a_vertex_inside_a_ball_of_another_link_proves_them_in_contact(chains):
    # Self pairs of concave meshes (example-robot-data's UR5, its SRDF): a vertex of one
    # link in a ball inside the other proves the two overlapping, before coal's two-mesh
    # queries.
    # Every proof judged by the tests' own model (the URDF's meshes by trimesh, placed by
    # yourdfpy's FK: surfaces meeting by coal, or one link's vertex inside the other by
    # the winding number); most pairs is_clear refuses are proven, its answers are the
    # same with and without the balls, and coal is asked far less. Bugs tried: the
    # vertices taken in the ball's frame without the links' relative placement (a proof
    # of links apart), the balls left out (no query saved).
    name = 'erd_ur5'
    chain = chains[name]
    geometry = RobotGeometry(chain, CollisionConfig(sampled_pairs=0),
                             srdf_xml=(ERD / 'robots/ur_description/srdf/ur5.srdf').read_text(),
                             package_dirs=[str(ERD.parent)])
    scene = geometry.scene(PlanningScene())
    arm = ArmGeometry(ARMS[name][0], ARMS[name][1], package_dirs=[str(ERD.parent)])
    meshes = {shape: (np.asarray(shape.vertices(), dtype=float).reshape(-1, 3),
                      sphere_fit.mesh_triangles(shape))
              for _, shape, _ in arm.shapes if isinstance(shape, coal.BVHModelBase)}
    rng = np.random.default_rng(43)
    proven, refused = 0, 0
    for q in chain.random_configuration(rng, 200):
        placed = {link: (shape, pose) for link, shape, pose in arm.placed(chain.joint_names, q)}
        for k, (a, b) in enumerate(geometry.self_pairs):
            if scene.kernel.closer_than(k, q, 0.005):
                proven += 1
                assert overlapping(*placed[geometry.links[a]], *placed[geometry.links[b]],
                                   meshes), (geometry.names[a], geometry.names[b])
        refused += not scene.is_clear(q, 0.005)
    assert proven >= 30 and refused >= 15, (proven, refused)

    bare = geometry.scene(PlanningScene())
    bare.kernel.use_inner(np.zeros(len(bare.geometry.geometryObjects) + 1), np.zeros((0, 3)),
                          np.zeros(0))
    with_balls, without = coal_queries(scene), coal_queries(bare)
    for q in chain.random_configuration(rng, 100):
        assert scene.is_clear(q, 0.005) == bare.is_clear(q, 0.005)
    assert len(with_balls) < 0.5 * len(without), (len(with_balls), len(without))


def test_a_fit_is_kept_and_a_damaged_one_is_fitted_again(tmp_path, monkeypatch):
    # Bug tried: a cached fit trusted as read (the halved radii are then used: the
    # containment assertion fails). Each "process" starts with an empty in-memory cache.
    def new_process():
        monkeypatch.setattr(sphere_fit, '_memory', OrderedDict())

    monkeypatch.setenv('DQ_PLANNER_CACHE', str(tmp_path))
    new_process()
    rng = np.random.default_rng(7)
    shape = coal.Box(0.12, 0.05, 0.03)
    first = body_spheres(shape)
    (kept,) = tmp_path.glob('*.npz')
    new_process()
    second = body_spheres(shape)  # read from the file
    assert np.array_equal(second.centres, first.centres)
    assert np.array_equal(second.radii, first.radii)
    kept.unlink()
    assert body_spheres(shape) is second  # kept in memory: the file is not read again
    np.savez(kept, centres=first.centres, radii=first.radii / 2, overshoot=first.overshoot)
    new_process()
    for fitted, body in ((body_spheres(shape), shape),
                         (body_spheres(coal.Box(0.2, 0.05, 0.03)), coal.Box(0.2, 0.05, 0.03))):
        points = surface_points(body, rng)
        reach = np.linalg.norm(points[:, None] - fitted.centres[None], axis=2) - fitted.radii
        assert reach.min(axis=1).max() <= 1e-9
    assert len(list(tmp_path.glob('*.npz'))) == 2  # another shape, another file


def l_prism(length: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (vertices, faces) of an L-shaped prism along z: 20 long, thin triangles."""
    profile = np.array([(0, 0), (0.1, 0), (0.1, 0.02), (0.02, 0.02), (0.02, 0.1), (0, 0.1)])
    vertices = np.vstack([np.column_stack((profile, np.full(6, z))) for z in (0.0, length)])
    sides = [f for i in range(6)
             for f in ((i, (i + 1) % 6, 6 + (i + 1) % 6), (i, 6 + (i + 1) % 6, 6 + i))]
    caps = [(0, 2, 1), (0, 3, 2), (0, 4, 3), (0, 5, 4)]
    faces = np.array(sides + caps + [(6 + a, 6 + c, 6 + b) for a, b, c in caps])
    return vertices - (0.0, 0.0, length / 2), faces


def test_a_long_concave_mesh_is_fitted_in_bounded_work():
    # A robot's pedestal or torso (example-robot-data's Baxter) has triangles of 0.5-0.7 m:
    # marking its surface by halving triangles until their edges were 2 mm long made 4^9
    # pieces of each and took the process past 24 GB. The surface is now sampled in rows,
    # about its area over the spacing squared however thin a triangle is; the fit of a
    # 1 m L-shaped prism (every side a 1 m sliver) must contain its surface and reach at
    # most its stated overshoot beyond it (its 2 cm walls leave few voxels inside: the
    # overshoot grows to 26 mm there). Bug tried: the old halving marks (12.7 million
    # points for this prism against 417 000; the bound fails).
    from dq_planner.sphere_fit import _surface_grid, mesh_spheres
    from scipy.spatial import cKDTree
    vertices, faces = l_prism(1.0)
    triangles = vertices[faces]
    spacing = 0.002
    marks = _surface_grid(triangles, spacing)
    area = np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0],
                                   triangles[:, 2] - triangles[:, 0]), axis=1).sum() / 2
    assert len(marks) <= 2 * area / (spacing / 2) ** 2 + 40 * 3 / (spacing / 2)
    rng = np.random.default_rng(3)
    surface = triangle_surface(vertices, faces, rng, 20000)
    assert cKDTree(marks).query(surface)[0].max() <= spacing
    fitted = mesh_spheres(coal_mesh(vertices, faces))
    reach = np.linalg.norm(surface[:, None] - fitted.centres[None], axis=2) - fitted.radii
    assert reach.min(axis=1).max() <= 1e-9  # the surface is inside the spheres
    points = (fitted.centres[:, None]
              + fitted.radii[:, None, None] * even_directions(24)).reshape(-1, 3)
    outside = points[winding_numbers(points, vertices, faces) < 0.5]
    beyond = distances_to(coal_mesh(vertices, faces), outside).max()
    assert beyond <= fitted.overshoot + 1e-6 and fitted.overshoot <= 0.03


def test_a_table_is_kept_and_a_damaged_one_is_made_again(geometries, tmp_path, monkeypatch):
    # The shipped Panda's tables made into an empty cache, read back as they were made,
    # and a kept table whose bounds were raised (a damaged or foreign file) made again.
    # Bug tried: a kept table trusted as read (the raised bounds are then used).
    def tables():
        monkeypatch.setattr(pair_tables, '_memory', OrderedDict())  # a new process
        geometry = RobotGeometry(geometries['panda'].chain,
                                 srdf_xml=(URDF_DIR / 'panda.srdf').read_text(),
                                 spheres=geometries['panda'].spheres,
                                 fine=geometries['panda'].fine)
        return geometry._tables

    monkeypatch.setenv('DQ_PLANNER_CACHE', str(tmp_path))
    made = tables()
    kept = sorted(tmp_path.glob('table-*.npz'))
    assert len(kept) == len(made) >= 2
    read = tables()
    for mine, theirs in zip(made, read):
        assert np.array_equal(mine.codes, theirs.codes) and mine.joints == theirs.joints
        assert np.array_equal(mine.fine_codes, theirs.fine_codes) and mine.low == theirs.low
    for path in kept:
        with np.load(path) as file:
            arrays = {name: file[name] for name in file.files}
        arrays['codes'] = np.full_like(arrays['codes'], 255)
        np.savez(path, **arrays)
    again = tables()
    for mine, theirs in zip(made, again):
        assert np.array_equal(mine.codes, theirs.codes)

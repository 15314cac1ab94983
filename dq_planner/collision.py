# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Collision geometry of the chain and the planning scene, on Pinocchio and coal.

:class:`RobotGeometry` reads the URDF's ``<collision>`` elements (boxes, spheres,
cylinders, capsules and meshes) on the chain's reduced model, so that links fixed to the
chain (a hand, a flange) move with it, and chooses the self-collision pairs: every pair of
bodies except those on the same or adjacent joints, pairs an SRDF disables, and, opt-in,
pairs never or always in collision over random configurations. :meth:`RobotGeometry.scene`
adds a planning scene's objects and gives a :class:`CollisionScene`, which answers
distances, the closest pair and the velocity-damper rows of a planning step.

Meshes are found as ROS tools find them (:mod:`dq_planner.mesh_files`). A mesh that is
convex (:func:`~dq_planner.collision_bodies.mesh_hull`) is queried as its convex hull, a
polytope for coal's GJK (about 45x faster than its triangles, and a body inside it counts
as penetration, which a surface query misses); other meshes keep their triangles, and
their hull (which holds them) answers first: a pair whose hulls are clear
by a threshold is clear by it, without the triangles (0.2-1 ms a query). The velocity
dampers steer by those hulls alone (they only shape the step; every check is exact).

Every query starts from the compiled kernel (:mod:`dq_planner.collision_kernel`): the
bodies as spheres that contain them, all pairs bounded from below in one call per
configuration (or per batch); the pairs those bounds cannot clear are bounded again by
finer spheres (each body's fine twin, FINE_OVERSHOOT). Only the pairs neither clears get
coal's exact distance, so every answer is the exact one. Self pairs two joints apart are
looked up in joint-space tables first (:mod:`dq_planner.pair_tables`, made once per robot:
:meth:`RobotGeometry.pair_tables`).

Distances are signed clearances [m] after padding: negative in penetration. Everything is
in Pinocchio's world frame (the reduced model's root); the damper rows are frame-free.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import itertools

import coal
from dq_planner.collision_bodies import (body_rates, bounding_sphere, convex_polytope,
                                         mesh_hull, placed, shape_of, sphere_kernel,
                                         surface_points)
from dq_planner.collision_kernel import SphereKernel
from dq_planner.config import CollisionConfig
from dq_planner.errors import UrdfError
from dq_planner.inner_balls import inner_balls
from dq_planner.mesh_files import check_meshes, package_directories, with_own_meshes
from dq_planner.pair_tables import pair_tables, PairTable, use_tables
from dq_planner.robot import RobotChain
from dq_planner.scene import PlanningScene
from dq_planner.sphere_fit import body_spheres, fine_spheres, Spheres
from lxml import etree
import numpy as np
import pinocchio as pin


# Random configurations are drawn with this seed when pairs are sampled at load.
SAMPLE_SEED = 0


@dataclass(frozen=True)
class Contact:
    """The closest pair of a query: the bodies' names and their clearance [m].

    ``escape`` (damper queries only): a unit direction (world frame) tangent to the
    contact along which body 1 gets around body 2 soonest: from body 2's centre towards
    its witness point, without the part along the normal.
    """

    first: str
    second: str
    clearance: float
    escape: tuple[float, float, float] | None = None

    def describe(self) -> str:
        """Return the pair in words, e.g. ``panda_link5 and 'shelf' at 3.2 mm``."""
        return f'{self.first} and {self.second} at {self.clearance * 1e3:.3g} mm'


def disabled_pairs_of_srdf(srdf_xml: str) -> set[frozenset[str]]:
    """Return the link pairs an SRDF's ``disable_collisions`` elements list."""
    try:
        root = etree.fromstring(srdf_xml.encode('utf-8'))
    except etree.XMLSyntaxError as error:
        raise UrdfError(f'cannot parse the SRDF: malformed XML: {error}') from error
    return {frozenset((e.get('link1', ''), e.get('link2', '')))
            for e in root.iterfind('disable_collisions')}


class RobotGeometry:
    """The chain's collision bodies and self-collision pairs, fixed once built.

    Picklable: it is rebuilt from the URDF in the receiving process (coal's shapes are
    not), with the pairs as chosen here.
    """

    def __init__(self, chain: RobotChain, config: CollisionConfig = CollisionConfig(),
                 srdf_xml: str = '', package_dirs: list[str] | None = None,
                 disabled: set[frozenset[str]] | None = None,
                 spheres: list[Spheres] | None = None,
                 hulls: list[tuple[np.ndarray, bool] | None] | None = None,
                 fine: list[Spheres | None] | None = None,
                 tables: list[PairTable] | None = None,
                 inner: list[Spheres | None] | None = None) -> None:
        """Build the geometry; raises UrdfError for a mesh that cannot be found.

        ``disabled`` (body-name pairs) replaces the SRDF and sampling, ``spheres`` (per
        body, in its own frame) and ``fine`` (the finer sets, None for none) the fitting,
        and ``hulls`` (per body, :func:`mesh_hull`'s
        answer) the hulls and the convexity test, ``tables`` the self pairs' joint-space
        tables (:mod:`dq_planner.pair_tables`) and ``inner`` the balls inside concave
        meshes (:mod:`dq_planner.inner_balls`), for unpickling.
        """
        self.chain, self.config, self.srdf_xml = chain, config, srdf_xml
        self.package_dirs = package_directories() if package_dirs is None else package_dirs
        urdf_xml = with_own_meshes(chain.urdf_xml, self.package_dirs)
        check_meshes(urdf_xml, self.package_dirs)
        try:
            full = pin.buildGeomFromUrdfString(chain.full_model, urdf_xml,
                                               pin.GeometryType.COLLISION, None,
                                               self.package_dirs)
        except ValueError as error:
            raise UrdfError(f'cannot build the collision geometry: {error}') from error
        self._full = full
        self.model, self.geometry = chain.reduce_geometry(full)
        outside = {j.name for j in chain.outside_joints}
        moved = {o.name for o in full.geometryObjects
                 if _below_any(chain.full_model, o.parentJoint, outside)}
        # Whether each body sits in its joint's frame the same way in every robot state.
        self.fixed = [o.name not in moved for o in self.geometry.geometryObjects]
        self._tables: list[PairTable] | None = []  # none while the pairs are chosen
        self._placements: tuple[tuple[tuple[str, float], ...],
                                tuple[pin.Model, list[pin.SE3]]] | None = None
        self.links = [self.model.frames[o.parentFrame].name
                      for o in self.geometry.geometryObjects]
        # A body is named by its link, with its index when the link has several.
        self.names = [link if self.links.count(link) == 1
                      else f'{link}[{self.links[:i].count(link)}]'
                      for i, link in enumerate(self.links)]
        # One Python object per shape: a mesh's triangles are read once for all below.
        shapes = [o.geometry for o in self.geometry.geometryObjects]
        self.hulls = hulls if hulls is not None else [mesh_hull(shape) for shape in shapes]
        concave = [hull is not None and not hull[1] for hull in self.hulls]
        # Points on each mesh (its vertices, its own frame) and balls inside each concave
        # one, to prove a contact before coal.
        self.surfaces = [surface_points(shape) for shape in shapes]
        self.inner = inner if inner is not None else [
            inner_balls(shape) if bent else None for shape, bent in zip(shapes, concave)]
        self.spheres = spheres if spheres is not None else [
            body_spheres(shape, concave=bent) for shape, bent in zip(shapes, concave)]
        self.fine = fine if fine is not None else [
            fine_spheres(shape, concave=bent) for shape, bent in zip(shapes, concave)]
        for obj, hull in zip(self.geometry.geometryObjects, self.hulls):
            if hull is not None and hull[1]:  # fitted on the mesh, queried as its hull
                obj.geometry = convex_polytope(hull[0])
        sample = disabled is None and config.self_collision and config.sampled_pairs > 0
        if disabled is None:
            link_pairs = disabled_pairs_of_srdf(srdf_xml) if srdf_xml else set()
            disabled = {frozenset((self.names[a], self.names[b]))
                        for a, b in self._candidate_pairs()
                        if frozenset((self.links[a], self.links[b])) in link_pairs}
        self.disabled = set(disabled)
        self.self_pairs = [] if not config.self_collision else [
            (a, b) for a, b in self._candidate_pairs()
            if frozenset((self.names[a], self.names[b])) not in self.disabled]
        if sample:
            self._disable_sampled(config.sampled_pairs)
        self._tables = tables
        if tables is None and self.self_pairs:
            CollisionScene(self, PlanningScene())  # its kernel makes the tables

    def __reduce__(self) -> tuple:
        """Rebuild from the URDF in the receiving process, with the same pairs."""
        return (RobotGeometry, (self.chain, self.config, self.srdf_xml, self.package_dirs,
                                self.disabled, self.spheres, self.hulls, self.fine,
                                self._tables, self.inner))

    def placed_at(self, joint_positions: tuple[tuple[str, float], ...]
                  ) -> tuple[pin.Model, list[pin.SE3]]:
        """Return the chain's model and every body's placement, outside joints as given.

        ``joint_positions``: (name, value) of joints outside the chain (fingers), as
        :class:`~dq_planner.scene.PlanningScene` holds them. The model's frames (a finger's
        link) and the placements (in each body's joint frame) follow them; its joints do
        not change. The last answer is kept.
        """
        if self._placements is None or self._placements[0] != joint_positions:
            model, geometry = self.chain.reduce_geometry(self._full, dict(joint_positions))
            self._placements = (joint_positions, (model, [o.placement.copy()
                                                          for o in geometry.geometryObjects]))
        return self._placements[1]

    @functools.cached_property
    def concave_hulls(self) -> dict[int, coal.ConvexBase]:
        """Coal's polytope of each concave mesh's hull, by body: made once, for every scene."""
        return {i: convex_polytope(hull[0]) for i, hull in enumerate(self.hulls)
                if hull is not None and not hull[1]}

    def pair_tables(self, kernel: SphereKernel) -> list[PairTable]:
        """Return the joint-space tables of the self pairs two joints apart, made once.

        ``kernel`` (a scene's: its first pairs are the self pairs) computes them.
        """
        if self._tables is None:
            objects = self.geometry.geometryObjects
            sets = {i: [placed(s, o.placement) for s in (self.spheres[i], self.fine[i])
                        if s is not None] for i, o in enumerate(objects)}
            self._tables = pair_tables(
                kernel, self.model, self.chain, self.self_pairs,
                [o.parentJoint for o in objects], self.fixed, sets,
                self.config.planning_distance + 2 * self.config.padding)
        return self._tables

    def _candidate_pairs(self) -> list[tuple[int, int]]:
        """Return the body pairs on different, non-adjacent joints."""
        parents = self.model.parents
        joints = [o.parentJoint for o in self.geometry.geometryObjects]
        return [(a, b) for a, b in itertools.combinations(range(len(joints)), 2)
                if joints[a] != joints[b] and parents[joints[a]] != joints[b]
                and parents[joints[b]] != joints[a]]

    def _disable_sampled(self, count: int) -> None:
        """Disable self pairs never or always in collision over ``count`` configurations."""
        scene = CollisionScene(self, PlanningScene())
        rng = np.random.default_rng(SAMPLE_SEED)
        hits = np.zeros(len(self.self_pairs), dtype=int)
        for q in self.chain.random_configuration(rng, count):
            hits += scene.self_collisions(q)
        for (a, b), n in zip(self.self_pairs, hits):
            if n in (0, count):
                self.disabled.add(frozenset((self.names[a], self.names[b])))
        self.self_pairs = [(a, b) for (a, b), n in zip(self.self_pairs, hits)
                           if n not in (0, count)]

    def scene(self, scene: PlanningScene) -> CollisionScene:
        """Return the collision queries of the robot in ``scene``."""
        return CollisionScene(self, scene)


def _below_any(model: pin.Model, joint: int, names: set[str]) -> bool:
    """Return whether ``joint`` or a joint it hangs from is one of ``names``."""
    while joint > 0:
        if model.names[joint] in names:
            return True
        joint = model.parents[joint]
    return False


def _witnesses(surfaces: list[np.ndarray | None], geometry: pin.GeometryModel
               ) -> tuple[np.ndarray, np.ndarray]:
    """Return (offsets, points in their joint's frame) of the bodies' surface points.

    ``surfaces``: the robot's bodies' points (own frame, None for none), the first bodies
    of ``geometry``; the scene's objects after them get none.
    """
    points = [s @ o.placement.rotation.T + o.placement.translation
              for s, o in zip(surfaces, geometry.geometryObjects) if s is not None]
    counts = [0 if s is None else len(s) for s in surfaces]
    counts += [0] * (len(geometry.geometryObjects) - len(surfaces))
    return (np.concatenate([[0], np.cumsum(counts)]).astype(np.intc),
            np.concatenate(points) if points else np.zeros((0, 3)))


def _inner(balls: list[Spheres | None], geometry: pin.GeometryModel
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (offsets, centres in their joint's frame, radii) of the balls inside bodies.

    ``balls``: the robot's bodies' (own frame, None for none), the first bodies of
    ``geometry``; placed as :func:`_witnesses` places points (a ball keeps its radius).
    """
    offsets, centres = _witnesses([None if b is None else b.centres for b in balls], geometry)
    radii = [b.radii for b in balls if b is not None]
    return offsets, centres, np.concatenate(radii) if radii else np.zeros(0)


# Samples of a path the kernel flags in its first call (first_contact); each next call
# takes twice as many: a path into a contact stops early, a clear one costs few calls.
FIRST_PIECE = 16
# How many samples' closing beyond the clearance a path's check asks a concave pair to be
# clear by (coal's margin query, before any distance): so many samples it then skips.
EXACT_LOOKAHEAD = 4
# At most this much beyond the threshold [m]: a margin query's cost grows fast with its
# margin (on example-robot-data's xArm7, 1-22 ms at 3-4 cm against 0.05-0.8 ms at 5 mm),
# and at a few samples' closing it mostly finds the pair inside it anyway.
EXACT_HOPE = 0.005


class CollisionScene:
    """Distance queries of the robot against itself and one planning scene.

    Holds Pinocchio's and coal's scratch data: one per thread.
    """

    def __init__(self, robot: RobotGeometry, scene: PlanningScene) -> None:
        """Add the scene's objects to a copy of the robot's geometry and choose the pairs."""
        self.robot = robot
        self.chain = robot.chain
        self.model = robot.model
        geometry = robot.geometry.copy()
        frames = self.model  # where the links are, for attached objects
        if scene.joint_positions:  # fingers where the robot's state has them
            frames, placements = robot.placed_at(scene.joint_positions)
            for obj, placement in zip(geometry.geometryObjects, placements):
                obj.placement = placement
        names = list(robot.names)
        links = list(robot.links)
        robot_bodies = list(range(len(names)))
        moving = [i for i in robot_bodies if geometry.geometryObjects[i].parentJoint != 0]
        world_from_base = np.linalg.inv(self.chain.base_from_world)
        attached, world, touching, object_of = [], [], {}, {}
        allowed = {frozenset(pair) for pair in scene.allowed_contacts}
        spheres = {i: placed(robot.spheres[i], geometry.geometryObjects[i].placement)
                   for i in robot_bodies}
        for obj in scene.objects:
            if obj.attach_link:
                frame = frames.frames[frames.getFrameId(obj.attach_link, pin.BODY)]
                joint, placement = frame.parentJoint, frame.placement.homogeneous
            else:
                joint, placement = 0, world_from_base
            base = placement @ obj.pose.matrix()
            for i, primitive in enumerate(obj.primitives):
                name = f"'{obj.name}'" if len(obj.primitives) == 1 else f"'{obj.name}'[{i}]"
                index = geometry.addGeometryObject(pin.GeometryObject(
                    name, joint, pin.SE3(base @ primitive.pose.matrix()), shape_of(primitive)))
                names.append(name)
                links.append(obj.attach_link)
                object_of[index] = obj.name
                if obj.attach_link:
                    spheres[index] = placed(body_spheres(shape_of(primitive)),
                                            geometry.geometryObjects[index].placement)
                    attached.append(index)
                    touching[index] = {obj.attach_link, *obj.touch_links}
                else:
                    world.append(index)
        pairs = [(a, b, 2) for a, b in robot.self_pairs]
        joints = [o.parentJoint for o in geometry.geometryObjects]
        for item in attached:
            pairs += [(body, item, 2) for body in robot_bodies
                      if joints[body] != joints[item] and links[body] not in touching[item]
                      and frozenset((links[body], object_of[item])) not in allowed]
        for item in world:
            pairs += [(body, item, 1) for body in moving
                      if frozenset((links[body], object_of[item])) not in allowed]
            pairs += [(part, item, 1) for part in attached
                      if frozenset((object_of[part], object_of[item])) not in allowed]
        self.geometry = geometry
        self.names = names
        self._body_joint = [int(j) for j in joints]  # each body's joint, plain ints
        self._pair_first = np.array([a for a, _, _ in pairs], dtype=int)
        self._pair_second = np.array([b for _, b, _ in pairs], dtype=int)
        self._pad = robot.config.padding * np.array([n for _, _, n in pairs], dtype=float)
        for a, b, _ in pairs:
            geometry.addCollisionPair(pin.CollisionPair(a, b))
        self._centres = [bounding_sphere(o.geometry)[0] for o in geometry.geometryObjects]
        fine = {i: placed(robot.fine[i], geometry.geometryObjects[i].placement)
                for i in robot_bodies if robot.fine[i] is not None}
        self.kernel = sphere_kernel(self.model, geometry, spheres, self._pair_first,
                                    self._pair_second, self._pad, fine)
        use_tables(self.kernel, robot.pair_tables(self.kernel))
        self.kernel.use_witnesses(*_witnesses(robot.surfaces, geometry))
        self.kernel.use_inner(*_inner(robot.inner, geometry))
        self._self_count = len(robot.self_pairs)
        self.data = self.model.createData()
        self.geometry_data = pin.GeometryData(geometry)
        # The hulls of the robot's concave meshes, and the pairs with one of them.
        self._hulls = robot.concave_hulls
        self._hulled = {k for k, (a, b, _) in enumerate(pairs)
                        if a in self._hulls or b in self._hulls}
        self._hull_request = coal.DistanceRequest()
        self._margin_request = coal.CollisionRequest(coal.CollisionRequestFlag.CONTACT, 1)
        # Attached objects included: a long part in the hand moves farther than the hand.
        rates = body_rates(self.model, self.chain, geometry, robot.config.padding)
        self.motion_rates = rates.max(axis=0, initial=0.0)
        # How fast a pair's bodies can close in per unit of each joint: the joints up to the
        # nearer body's move both rigidly, so only the joints between them count.
        self._pair_rates = np.zeros((len(pairs), self.chain.dof))
        for k, (a, b, _) in enumerate(pairs):
            near, far = sorted((a, b), key=lambda body: joints[body])
            self._pair_rates[k, joints[near]:] = rates[far, joints[near]:]

    @property
    def pair_count(self) -> int:
        """Number of pairs checked."""
        return len(self._pair_first)

    def _place(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, self.chain.pinocchio_configuration(q))
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)

    def _distance(self, k: int) -> coal.DistanceResult:
        return pin.computeDistance(self.geometry, self.geometry_data, int(k))

    def _hull_distance(self, k: int) -> coal.DistanceResult | None:
        """Return coal's distance of pair k with its concave meshes as their hulls.

        None when neither body is a concave mesh. Never more than the exact distance (a
        hull holds its mesh). The placements are those of the last ``_place``.
        """
        if k not in self._hulled:
            return None
        shapes = []
        for body in (int(self._pair_first[k]), int(self._pair_second[k])):
            where = self.geometry_data.oMg[body]
            shapes += [self._hulls.get(body, self.geometry.geometryObjects[body].geometry),
                       coal.Transform3s(where.rotation, where.translation)]
        result = coal.DistanceResult()
        coal.distance(*shapes, self._hull_request, result)
        return result

    def _within(self, k: int, margin: float) -> bool:
        """Return whether pair k's bodies are closer than ``margin`` [m].

        coal's collision query with that security margin: its traversal prunes what is
        farther, about 4x sooner than the distance between triangle meshes. Placements are
        those of the last ``_place``.
        """
        shapes = []
        for body in (int(self._pair_first[k]), int(self._pair_second[k])):
            where = self.geometry_data.oMg[body]
            shapes += [self.geometry.geometryObjects[body].geometry,
                       coal.Transform3s(where.rotation, where.translation)]
        self._margin_request.security_margin = margin
        result = coal.CollisionResult()
        coal.collide(*shapes, self._margin_request, result)
        return result.isCollision()

    def _proven_closer(self, k: int, q: np.ndarray, threshold: float) -> bool:
        """Return whether a vertex of pair k's mesh proves its clearance below ``threshold``.

        At q (dof,); the kernel's test of the mesh's vertices against the other body, a
        primitive, or against the balls inside the other link's concave mesh
        (:meth:`SphereKernel.closer_than`): microseconds, where coal's queries of a mesh
        take 0.1-0.3 ms. False proves nothing.
        """
        margin = threshold + self._pad[k]
        return (k in self.kernel.provable and 0.0 < margin < np.inf
                and self.kernel.closer_than(k, q, margin))

    def _clear_by(self, k: int, threshold: float) -> bool:
        """Return whether pair k's clearance is at least ``threshold`` [m].

        As ``_at_least(k, threshold) >= threshold``, without the triangles' distance: for
        concave meshes the margin query decides.
        """
        if k in self._hulled and 0.0 < threshold + self._pad[k] < np.inf:
            hull = self._hull_distance(k)
            return (hull.min_distance - self._pad[k] >= threshold
                    or not self._within(k, threshold + self._pad[k]))
        return self._at_least(k, threshold) >= threshold

    def _at_least(self, k: int, threshold: float, hoped: float | None = None) -> float:
        """Return pair k's clearance [m], or a lower bound of it when that is >= threshold.

        The hulls of concave meshes answer first (GJK, microseconds); then, for a finite
        positive threshold, coal's collision query with a margin says whether the triangles
        are clear by ``hoped`` (default: the threshold; a path's check hopes for more, to skip
        samples), which is then the bound; the triangles' distance (0.2-1 ms) is computed
        only for a pair closer than that.
        """
        hull = self._hull_distance(k)
        if hull is not None and hull.min_distance - self._pad[k] >= threshold:
            return hull.min_distance - self._pad[k]
        hoped = threshold if hoped is None else max(hoped, threshold)
        # coal takes no negative margin for meshes: a penetration's depth is asked exactly.
        if hull is not None and 0.0 < hoped + self._pad[k] < np.inf:
            if not self._within(k, hoped + self._pad[k]):
                return hoped
        return self._distance(k).min_distance - self._pad[k]

    def _clear_ahead(self, k: int, within: float, hoped: float) -> float:
        """Return a lower bound of pair k's clearance [m] for a path's check, or -inf.

        At least ``within`` when the pair is clear by that (``hoped`` when by that), -inf
        when it is closer. For a concave mesh its hull answers first, then coal's margin
        queries: at ``within`` (a pair closer than that is the path's contact), then at
        ``hoped``. Its triangles' distance (0.2-1 ms, several margin queries' time) is never
        computed: a pair clear by ``within`` but not by ``hoped`` skips no sample. Other
        pairs: as :meth:`_at_least`.
        """
        if k not in self._hulled or not 0.0 < within + self._pad[k] < np.inf:
            return self._at_least(k, within, hoped)
        hull = self._hull_distance(k).min_distance - self._pad[k]
        if hull >= within:
            return hull
        if self._within(k, within + self._pad[k]):
            return -np.inf
        hoped = max(hoped, within)
        return hoped if not self._within(k, hoped + self._pad[k]) else within

    def self_collisions(self, q: np.ndarray) -> np.ndarray:
        """Return whether each self-collision pair is in collision (clearance below 0) at q.

        Exact: the kernel clears most pairs, coal decides the others.
        """
        hits = np.zeros(self._self_count, dtype=bool)
        due = [k for k in self.kernel.below(q, 0.0, fine=True) if k < self._self_count]
        if due:
            self._place(q)
            for k in due:
                hits[k] = self._at_least(k, 0.0) < 0.0
        return hits

    def closest(self, q: np.ndarray, within: float = np.inf) -> Contact | None:
        """Return the closest pair at q, or None when no pair is closer than ``within`` [m].

        Pairs the kernel's bounds clear by ``within`` (or by the best so far) get no exact
        query.
        """
        if not self.pair_count:
            return None
        # The bounds hold for separated bodies: below 0 they do not order penetrations.
        bounds = self.kernel.bounds(q, max(within, 0.0), fine=within < np.inf)
        if bounds.min() >= max(within, 0.0):
            return None
        self._place(q)
        best, best_k = np.inf, -1
        for k in np.argsort(bounds):
            if bounds[k] >= max(min(best, within), 0.0):
                break
            d = self._at_least(k, min(best, within))
            if d < best:
                best, best_k = d, k
        if best_k < 0 or best >= within:
            return None
        return Contact(self.names[self._pair_first[best_k]],
                       self.names[self._pair_second[best_k]], float(best))

    def is_clear(self, q: np.ndarray, within: float) -> bool:
        """Return whether no pair at q is closer than ``within`` [m]: closest's None, sooner.

        For a yes or no (a sampling planner's validity check): pairs the kernel cannot
        clear are tried by their meshes' vertices first (:meth:`_proven_closer`), then get
        exact queries, and the first one closer ends it. ``q`` may be any sequence of
        floats (dof,).
        """
        if not self.pair_count:
            return True
        due = self.kernel.below(q, max(within, 0.0), fine=True)
        if not due:
            return True
        q = np.asarray(q, dtype=float)
        # (Capsules and primitives have no points to prove anything with: nothing is tried.)
        if self.kernel.provable and any(self._proven_closer(k, q, within) for k in due):
            return False
        self._place(q)
        for k in due:
            if not self._clear_by(k, within):
                return False
        return True

    def first_contact(self, samples: np.ndarray, joint_steps: np.ndarray,
                      within: float = 0.0) -> tuple[int, Contact] | None:
        """Return (index, pair) of the first sample closer than ``within`` [m], or None.

        :meth:`first_closer`, and the pair at that sample (:meth:`contact_at`).
        """
        i = self.first_closer(samples, joint_steps, within)
        return None if i is None else (i, self.contact_at(samples[i], within))

    def contact_at(self, q: np.ndarray, within: float) -> Contact:
        """Return the pair that a check found closer than ``within`` [m] at q, for its message.

        The closest pair within ``within``; at a clearance equal to it to within coal's
        tolerance (a margin query and a distance may disagree there), the closest pair.
        """
        return self.closest(q, within) or self.closest(q)

    def first_closer(self, samples: np.ndarray, joint_steps: np.ndarray,
                     within: float = 0.0) -> int | None:
        """Return the index of the first sample closer than ``within`` [m], or None.

        ``joint_steps`` (dof,) bounds how far each joint moves from one sample to the next
        [rad or m]: a pair's bodies then close in by at most ``s_k`` per sample (its rates
        of the joints between them times the steps), so a clearance c_k, bounded by the
        kernel or exact, lets the pair skip the next ``floor((c_k - within) / s_k)``
        samples (conservative advancement). The kernel flags pairs in pieces of samples
        (FIRST_PIECE, doubling), so a contact early on ends the check early; only flagged
        pairs get an exact query. The answer is that of checking every sample exactly.
        """
        if not self.pair_count or not len(samples):
            return None
        clear = max(within, 0.0)  # a bound proves clearances from 0 up
        closing = np.maximum(self._pair_rates @ np.abs(joint_steps), 1e-12)
        due = np.zeros(self.pair_count, dtype=np.intc)  # samples known clear, per pair
        start, size = 0, FIRST_PIECE
        placed = -1  # the sample coal's placements are at
        while start < len(samples):
            end = min(start + size, len(samples))
            piece = samples[start:end]
            below = self.kernel.below_path(piece, closing, clear, due)
            row, k, d = 0, -1, 0.0
            while (pending := self.kernel.next_exact(
                    below, piece, row, k, d, within, clear, closing, due, len(samples),
                    EXACT_LOOKAHEAD, EXACT_HOPE)) is not None:
                row, k, hope = pending
                i = start + row
                if self._proven_closer(k, samples[i], within):
                    return i
                if placed != i:
                    self._place(samples[i])
                    placed = i
                d = self._clear_ahead(k, within, hope)
                if d < within:
                    return i
            start, size = end, 2 * size
        return None

    def clearance(self, q: np.ndarray) -> float:
        """Return the smallest clearance [m] at q (inf without pairs)."""
        contact = self.closest(q)
        return np.inf if contact is None else contact.clearance

    def damper_rows(self, q: np.ndarray, config: CollisionConfig, keep: float | None = None
                    ) -> tuple[np.ndarray, np.ndarray, Contact | None]:
        """Return (A, b, closest) with ``A dq <= b`` the velocity dampers of the pairs at q.

        One row per pair closer than the influence distance d_i:
        ``-n^T (J_p2 - J_p1) dq <= damper_gain (d - d_s)``, d_s ``keep`` (by default the
        config's planning distance), n the unit normal from body 1's
        witness point to body 2's, J_p a witness point's Jacobian. ``closest`` is the
        closest of those pairs (None when no pair is within d_i). A concave mesh counts as
        its hull here: d is then at most the exact distance (the rows steer; the checks
        after each step are exact).
        """
        dof = self.chain.dof
        if not self.pair_count:
            return np.zeros((0, dof)), np.zeros(0), None
        near = self.kernel.below(q, config.influence_distance, fine=True)
        if not near:
            return np.zeros((0, dof)), np.zeros(0), None
        self._place(q)
        found, best = [], None  # (pair, clearance, coal's result)
        for k in near:
            result = self._hull_distance(k)  # the dampers steer by the hulls
            result = self._distance(k) if result is None else result
            d = result.min_distance - self._pad[k]
            if d < config.influence_distance:
                found.append((k, d, result))
                if best is None or d < best[1]:
                    best = found[-1]
        if not found:
            return np.zeros((0, dof)), np.zeros(0), None
        pin.computeJointJacobians(self.model, self.data)
        jacobians = {}  # joint -> (its Jacobian, its origin)
        rows = np.zeros((len(found), dof))
        for row, (k, _, result) in zip(rows, found):
            a, b, c = np.asarray(result.normal).tolist()
            for body, point, sign in ((self._pair_first[k], result.getNearestPoint1(), 1.0),
                                      (self._pair_second[k], result.getNearestPoint2(), -1.0)):
                joint = self._body_joint[body]
                if joint == 0:
                    continue
                if joint not in jacobians:
                    jacobians[joint] = (pin.getJointJacobian(self.model, self.data, joint,
                                                             pin.LOCAL_WORLD_ALIGNED),
                                        self.data.oMi[joint].translation)
                jacobian, origin = jacobians[joint]
                x, y, z = (np.asarray(point) - origin).tolist()
                # n . (v + w x r) = n . v + (r x n) . w: the wrench (n, r x n) on the twist
                row += sign * (np.array((a, b, c, y * c - z * b, z * a - x * c, x * b - y * a))
                               @ jacobian)
        k, d, result = best
        closest = Contact(self.names[self._pair_first[k]], self.names[self._pair_second[k]],
                          float(d), self._escape(k, result, np.asarray(result.normal)))
        keep = config.planning_distance if keep is None else keep
        bounds = config.damper_gain * (np.array([f[1] for f in found]) - keep)
        return rows, bounds, closest

    def _escape(self, k: int, result: coal.DistanceResult,
                normal: np.ndarray) -> tuple[float, float, float]:
        """Return the unit escape direction of pair k (see :class:`Contact`)."""
        second = int(self._pair_second[k])
        centre = self.geometry_data.oMg[second].act(self._centres[second])
        for direction in (np.asarray(result.getNearestPoint2()) - centre, np.array((0, 0, 1.0)),
                          np.array((1.0, 0, 0))):
            tangent = direction - (direction @ normal) * normal
            norm = float(np.linalg.norm(tangent))
            if norm > 1e-3:
                return tuple(float(v) for v in tangent / norm)
        return (0.0, 0.0, 1.0)

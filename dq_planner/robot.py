# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A serial kinematic chain from a URDF: joint limits, forward kinematics and Jacobians.

yourdfpy parses and validates the URDF and finds the chain; Pinocchio computes the
kinematics on a model reduced to the chain (every joint outside it locked at zero).

Joint coordinates are one number per joint, in the chain's order from base to tip, as
in a ``sensor_msgs/JointState``: an angle [rad] for revolute and continuous joints, a
distance [m] for prismatic ones. Pinocchio stores a continuous joint as (cos, sin); the
conversion happens here only. All poses and Jacobians are in the base link's frame.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import io
import itertools
from pathlib import Path
import threading
from typing import TYPE_CHECKING

from dq_planner.dual_quaternion import DualQuaternion
from dq_planner.errors import (InvalidInputError, JointLimitError, NoChainError, UnknownLinkError,
                               UnsupportedJointError, UrdfError)
from lxml import etree
import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    import yourdfpy


MOVABLE_TYPES = ('revolute', 'continuous', 'prismatic')
# Range [rad] that random restarts sample for a continuous joint.
CONTINUOUS_SAMPLE_RANGE = np.pi
FULL_TURN = 2.0 * np.pi


@dataclass(frozen=True)
class ChainJoint:
    """A movable joint of the chain with its URDF limits (rad or m, rad/s or m/s)."""

    name: str
    kind: str
    lower: float
    upper: float
    velocity: float


def _parse(urdf_xml: str) -> yourdfpy.URDF:
    # Imported here: yourdfpy imports trimesh (about 1 s), which a process that receives a
    # built (pickled) chain, such as a core process, never needs.
    import yourdfpy
    try:  # yourdfpy quietly recovers from broken XML; a robot description must not be broken
        etree.fromstring(urdf_xml.encode('utf-8'))
    except etree.XMLSyntaxError as error:
        raise UrdfError(f'cannot parse the URDF: malformed XML: {error}') from error
    try:
        robot = yourdfpy.URDF.load(io.BytesIO(urdf_xml.encode('utf-8')),
                                   build_scene_graph=False, load_meshes=False,
                                   build_collision_scene_graph=False,
                                   load_collision_meshes=False)
    except Exception as error:  # lxml, yourdfpy and ValueError alike: report the cause.
        raise UrdfError(f'cannot parse the URDF: {error}') from error
    if robot.robot is None or not robot.robot.links:
        raise UrdfError('the URDF has no links')
    return robot


def _chain_joints(robot: yourdfpy.URDF, base_link: str, tip_link: str) -> list[ChainJoint]:
    links = [link.name for link in robot.robot.links]
    for role, link in (('base_link', base_link), ('tip_link', tip_link)):
        if link not in links:
            raise UnknownLinkError(role, link, links)
    parent_joint = {joint.child: joint for joint in robot.robot.joints}
    path = []
    link = tip_link
    while link != base_link:
        if link not in parent_joint:
            raise NoChainError(base_link, tip_link)
        joint = parent_joint[link]
        path.append(joint)
        link = joint.parent
    chain = []
    for joint in reversed(path):
        if joint.type == 'fixed':
            continue
        if joint.type not in MOVABLE_TYPES:
            raise UnsupportedJointError(joint.name, f'joint type {joint.type!r} is not supported '
                                        f'(revolute, continuous, prismatic and fixed are)')
        if joint.mimic is not None:
            raise UnsupportedJointError(joint.name, 'mimic joints inside the chain are not '
                                        'supported; choose a chain without them')
        chain.append(_chain_joint(joint))
    if not chain:
        raise UrdfError(f'the chain from {base_link!r} to {tip_link!r} has no movable joint')
    return chain


@dataclass(frozen=True)
class OutsideJoint:
    """A movable joint outside the chain (a finger): its limits and what it mimics.

    A mimic joint is at ``multiplier * q[mimics] + offset`` (URDF ``<mimic>``).
    """

    name: str
    lower: float
    upper: float
    mimics: str = ''
    multiplier: float = 1.0
    offset: float = 0.0
    child: str = ''  # the link it moves


def _outside_joints(robot: yourdfpy.URDF, chain: tuple[str, ...]) -> tuple[OutsideJoint, ...]:
    found = []
    for joint in robot.robot.joints:
        if joint.type in ('fixed', 'floating', 'planar') or joint.name in chain:
            continue
        limit = joint.limit
        lower = -np.inf if limit is None or limit.lower is None else float(limit.lower)
        upper = np.inf if limit is None or limit.upper is None else float(limit.upper)
        if joint.type == 'continuous':
            lower, upper = -np.inf, np.inf
        mimic = joint.mimic
        found.append(OutsideJoint(joint.name, lower, upper, child=joint.child)
                     if mimic is None else
                     OutsideJoint(joint.name, lower, upper, mimic.joint,
                                  float(mimic.multiplier if mimic.multiplier is not None
                                        else 1.0),
                                  float(mimic.offset if mimic.offset is not None else 0.0),
                                  joint.child))
    return tuple(found)


def _chain_joint(joint: yourdfpy.Joint) -> ChainJoint:
    limit = joint.limit
    velocity = None if limit is None else limit.velocity
    if velocity is None or not velocity > 0.0:
        raise UnsupportedJointError(joint.name, 'the URDF gives no positive velocity limit')
    if joint.type == 'continuous':
        return ChainJoint(joint.name, joint.type, -np.inf, np.inf, float(velocity))
    lower, upper = limit.lower, limit.upper
    if lower is None or upper is None or not np.isfinite([lower, upper]).all():
        raise UnsupportedJointError(joint.name, 'the URDF gives no finite lower/upper limits')
    if not lower < upper:
        raise UnsupportedJointError(joint.name, f'lower limit {lower} is not below upper '
                                    f'limit {upper}')
    return ChainJoint(joint.name, joint.type, float(lower), float(upper), float(velocity))


class RobotChain:
    """Kinematics of the chain from ``base_link`` to ``tip_link`` of a URDF."""

    def __init__(self, urdf_xml: str, base_link: str, tip_link: str) -> None:
        """Build the chain; raises a :class:`UrdfError` subclass saying what is wrong."""
        robot = _parse(urdf_xml)
        self.joints = tuple(_chain_joints(robot, base_link, tip_link))
        self.base_link, self.tip_link = base_link, tip_link
        self.joint_names = tuple(j.name for j in self.joints)
        self.outside_joints = _outside_joints(robot, self.joint_names)
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.velocity_limits = np.array([j.velocity for j in self.joints])
        finite = np.isfinite(self.lower)
        self.center = 0.5 * (np.where(finite, self.lower, 0.0) + np.where(finite, self.upper, 0.0))
        self._sample_lower = np.where(finite, self.lower, -CONTINUOUS_SAMPLE_RANGE)
        self._sample_span = (np.where(finite, self.upper, CONTINUOUS_SAMPLE_RANGE)
                             - self._sample_lower)
        # Revolute joints whose range spans a whole turn: q and q +- 2 pi are the same pose.
        self._turnable = np.array([j.kind == 'revolute' and j.upper - j.lower >= FULL_TURN
                                   for j in self.joints])
        self._turn_scale = self._turnable / FULL_TURN
        self._any_turnable = bool(self._turnable.any())
        try:
            self._full_model = pin.buildModelFromXML(urdf_xml)
        except Exception as error:
            raise UrdfError(f'Pinocchio cannot build the URDF: {error}') from error
        self._full_data = self._full_model.createData()
        self.urdf_xml = urdf_xml
        self._locked = [i for i in range(1, self._full_model.njoints)
                        if self._full_model.names[i] not in self.joint_names]
        try:
            self._model = pin.buildReducedModel(self._full_model, self._locked,
                                                pin.neutral(self._full_model))
        except Exception as error:  # e.g. a movable joint named as a link (Pinocchio 4.1)
            raise UrdfError(f'Pinocchio cannot reduce the model to the chain: {error}') from error
        self._data = self._model.createData()
        if tuple(self._model.names[1:]) != self.joint_names:
            raise UrdfError(f'Pinocchio ordered the chain joints as {list(self._model.names[1:])}'
                            f', expected {list(self.joint_names)}')
        self._continuous = [j.kind == 'continuous' for j in self.joints]
        self._idx_q = [self._model.joints[i].idx_q for i in range(1, self._model.njoints)]
        # A link name means the link's (BODY) frame, also where a joint has the same name.
        self._tip = self._model.getFrameId(tip_link, pin.BODY)
        base = self._model.getFrameId(base_link, pin.BODY)
        pin.framesForwardKinematics(self._model, self._data, pin.neutral(self._model))
        self._base_inverse = self._data.oMf[base].inverse()
        self._base_rotation_t = self._base_inverse.rotation.copy()
        self._base_is_root = self._data.oMf[base].isIdentity(1e-12)
        # Pinocchio's world (the reduced model's root) as seen from the base link.
        self.base_from_world = self._base_inverse.homogeneous

    def reduce_geometry(self, geometry: pin.GeometryModel,
                        outside: dict[str, float] | None = None
                        ) -> tuple[pin.Model, pin.GeometryModel]:
        """Return the chain's model and ``geometry`` (built on the full URDF) reduced to it.

        Geometry on a joint outside the chain moves to the nearest chain joint (or to the
        root), placed with that joint at ``outside_positions(outside)``: links fixed to the
        chain, such as a hand and its fingers, move with it.
        """
        reference = pin.neutral(self._full_model)
        for name, value in self.outside_positions(outside or {}).items():
            joint = self._full_model.getJointId(name)
            if joint < self._full_model.njoints and self._full_model.nqs[joint] == 1:
                reference[self._full_model.idx_qs[joint]] = value
        return pin.buildReducedModel(self._full_model, geometry, self._locked, reference)

    def outside_positions(self, given: dict[str, float]) -> dict[str, float]:
        """Return every outside joint's position [rad or m] from ``given`` (name: value).

        A joint not given is at zero; a mimic joint follows the joint it mimics (unless
        given itself); every value is clipped to the joint's limits. Names that are not
        outside joints are ignored.
        """
        values = {j.name: float(given.get(j.name, 0.0)) for j in self.outside_joints}
        for j in self.outside_joints:
            if j.mimics and j.name not in given and j.mimics in values:
                values[j.name] = j.multiplier * values[j.mimics] + j.offset
        return {j.name: float(np.clip(values[j.name], j.lower, j.upper))
                for j in self.outside_joints}

    @property
    def full_model(self) -> pin.Model:
        """Pinocchio's model of the whole URDF (geometry is built on it)."""
        return self._full_model

    @property
    def all_joint_names(self) -> tuple[str, ...]:
        """Every movable joint of the URDF, in the chain or not (fingers, a second arm)."""
        return tuple(self._full_model.names[1:])

    @property
    def dof(self) -> int:
        """Number of movable joints in the chain."""
        return len(self.joints)

    # -- configurations ---------------------------------------------------------------
    def pinocchio_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return Pinocchio's configuration vector of joint coordinates q."""
        if not any(self._continuous):
            return np.asarray(q, dtype=float)
        out = np.empty(self._model.nq)
        for value, start, continuous in zip(q, self._idx_q, self._continuous):
            if continuous:
                out[start:start + 2] = (np.cos(value), np.sin(value))
            else:
                out[start] = value
        return out

    def random_configuration(self, rng: np.random.Generator,
                             count: int | None = None) -> np.ndarray:
        """Return joint coordinates drawn uniformly within the limits, (dof,) or (count, dof)."""
        size = self.dof if count is None else (count, self.dof)
        return self._sample_lower + self._sample_span * rng.random(size)

    def turned_towards(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """Return q with whole turns added to revolute joints of range >= 2 pi.

        Each such joint gets the value, among ``q_i + 2 pi k`` within its limits, nearest
        to ``reference_i`` (in the limits too); the tip pose does not change. Other joints
        are returned as they are. q and reference must be within the limits; q may be a
        stack of configurations (n, dof).
        """
        if not self._any_turnable:
            return q
        turned = q + FULL_TURN * np.rint((reference - q) * self._turn_scale)
        turned -= FULL_TURN * (turned > self.upper)
        turned += FULL_TURN * (turned < self.lower)
        return turned

    def equivalent_configurations(self, q: np.ndarray, reference: np.ndarray,
                                  count: int = 16) -> np.ndarray:
        """Return up to ``count`` configurations (k, dof) with the tip pose and geometry of q.

        Whole turns added to the revolute joints of range >= 2 pi, within the limits, nearest
        to ``reference`` first. A motion from the reference may reach one turn of a joint and
        not another (a UR elbow cannot pass its folded position).
        """
        options = [[v + FULL_TURN * k for k in (-2, -1, 0, 1, 2)
                    if low <= v + FULL_TURN * k <= high] if turnable else [v]
                   for v, low, high, turnable in zip(q, self.lower, self.upper, self._turnable)]
        combos = np.array(list(itertools.product(*options)))
        order = np.argsort(np.linalg.norm(combos - reference, axis=1), kind='stable')
        return combos[order[:count]]

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Return q clipped into the joint limits."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def check_configuration(self, q: np.ndarray, tolerance: float = 0.0,
                            field: str = 'configuration') -> np.ndarray:
        """Return q as a float array after checking its size, finiteness and limits.

        Raises InvalidInputError for a wrong size or a non-finite value, and JointLimitError
        for a joint outside its limits by more than ``tolerance`` (rad or m).
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise InvalidInputError(field, f'expected {self.dof} joint values, got {q.size}')
        if not np.isfinite(q).all():
            bad = self.joint_names[int(np.flatnonzero(~np.isfinite(q))[0])]
            raise InvalidInputError(field, f'joint {bad} is not a finite number')
        outside = (q < self.lower - tolerance) | (q > self.upper + tolerance)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise JointLimitError(self.joint_names[i], q[i], self.lower[i], self.upper[i])
        return self.clip(q)

    # -- kinematics -------------------------------------------------------------------
    def _tip_placement(self) -> pin.SE3:
        pin.updateFramePlacement(self._model, self._data, self._tip)
        world_m_tip = self._data.oMf[self._tip]
        return world_m_tip if self._base_is_root else self._base_inverse * world_m_tip

    def tip_placement(self, q: np.ndarray) -> pin.SE3:
        """Return ``baseMtip`` at joint coordinates q (a copy, not Pinocchio's buffer)."""
        pin.forwardKinematics(self._model, self._data, self.pinocchio_configuration(q))
        return pin.SE3(self._tip_placement())

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Return the 4x4 pose of the tip link in the base frame (metres)."""
        return self.tip_placement(q).homogeneous

    def tip_pose(self, q: np.ndarray) -> DualQuaternion:
        """Return the tip pose in the base frame as a unit dual quaternion."""
        return DualQuaternion.from_se3(self.tip_placement(q))

    def gamma_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the tip's ``gamma = [p; a]`` (7,) and the tip Jacobian at q.

        ``p`` is the tip position [m] and ``a`` its quaternion (w, x, y, z), w >= 0. The
        Jacobian (6 x dof) maps joint velocities to ``[pdot; omega]``: the velocity of the
        tip origin and the angular velocity, both in base-frame axes (Pinocchio's
        LOCAL_WORLD_ALIGNED with the base as world). This is the loops' hot path.
        """
        jacobian = self._world_jacobian(q)
        placement = self._data.oMf[self._tip]
        if not self._base_is_root:
            placement = self._base_inverse * placement
            rotation = self._base_rotation_t
            jacobian = np.vstack((rotation.dot(jacobian[:3]), rotation.dot(jacobian[3:])))
        x, y, z, w = pin.Quaternion(placement.rotation).coeffs().tolist()
        px, py, pz = placement.translation.tolist()
        return np.array((px, py, pz, w, x, y, z)), jacobian

    def world_jacobian_and_tip(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the tip Jacobian (6 x dof) and tip placement (4x4), in Pinocchio's world.

        The raw form of :meth:`gamma_and_jacobian` for :class:`~dq_planner.step_kernel.GoalStep`,
        which takes both to the base frame with ``base_from_world``: the Jacobian maps joint
        velocities to ``[pdot; omega]`` of the tip origin in world axes.
        """
        jacobian = self._world_jacobian(q)
        return jacobian, self._data.oMf[self._tip].homogeneous

    def _world_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Return the tip Jacobian in world axes at q; also fills ``oMf[tip]``."""
        # One call does the kinematics of the joints up to the tip and fills oMf[tip].
        return pin.computeFrameJacobian(self._model, self._data,
                                        self.pinocchio_configuration(q), self._tip,
                                        pin.LOCAL_WORLD_ALIGNED)

    def world_tip(self, q: np.ndarray) -> np.ndarray:
        """Return the tip placement (4x4) in Pinocchio's world at q (see ``base_from_world``)."""
        pin.forwardKinematics(self._model, self._data, self.pinocchio_configuration(q))
        return pin.updateFramePlacement(self._model, self._data, self._tip).homogeneous

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return tip position [m], tip quaternion (w, x, y, z) and tip Jacobian at q.

        The Jacobian is the one of :meth:`gamma_and_jacobian`.
        """
        gamma, jacobian = self.gamma_and_jacobian(q)
        return gamma[:3], gamma[3:], jacobian

    def has_link(self, name: str) -> bool:
        """Return whether ``name`` is a URDF link (not a joint, not Pinocchio's universe)."""
        return name != 'universe' and self._full_model.existFrame(name, pin.BODY)

    def joints_to_link(self, link: str) -> tuple[str, ...]:
        """Return the movable joints between the base link and ``link``, base to tip.

        The link's pose in the base frame depends on these joints and on no others.
        """
        model = self._full_model
        if not self.has_link(link):
            raise InvalidInputError('frame_id', f'{link!r} is not a link of the robot')

        def supports(name: str) -> set[int]:
            return set(model.supports[model.frames[model.getFrameId(name, pin.BODY)].parentJoint])

        base_side, link_side = supports(self.base_link), supports(link)
        return tuple(model.names[i] for i in sorted(base_side ^ link_side))

    def link_pose(self, link: str, joint_positions: dict[str, float]) -> np.ndarray:
        """Return the 4x4 pose of any URDF link in the base frame.

        ``joint_positions`` maps joint names to positions (rad or m); joints it does not
        name, inside or outside the chain, are taken at zero.
        """
        model, data = self._full_model, self._full_data
        if not self.has_link(link):
            raise InvalidInputError('frame_id', f'{link!r} is not a link of the robot')
        q = pin.neutral(model)
        for i in range(1, model.njoints):
            value = joint_positions.get(model.names[i])
            joint = model.joints[i]
            if value is None:
                continue
            if joint.nq == 2:
                q[joint.idx_q:joint.idx_q + 2] = (np.cos(value), np.sin(value))
            elif joint.nq == 1:
                q[joint.idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        base = data.oMf[model.getFrameId(self.base_link, pin.BODY)]
        return (base.inverse() * data.oMf[model.getFrameId(link, pin.BODY)]).homogeneous


def load_chain(urdf: str | Path, base_link: str, tip_link: str) -> RobotChain:
    """Return the chain from ``base_link`` to ``tip_link``.

    ``urdf`` is the URDF XML text or the path of a URDF file. Raises a UrdfError subclass
    for a missing file, malformed XML, an unknown link, no chain or no movable joint.
    """
    text = str(urdf)
    if not text.lstrip().startswith('<'):
        path = Path(text)
        if not path.is_file():
            raise UrdfError(f'URDF file not found: {path}')
        text = path.read_text(encoding='utf-8')
    if not text.strip():
        raise UrdfError('the URDF is empty')
    return RobotChain(text, base_link, tip_link)


class SharedChain:
    """A RobotChain for several threads: each of its calls holds the chain's lock.

    Pinocchio's Data is scratch space that every kinematics call writes, so two threads
    calling one chain at once can read each other's results; one lock is cheaper in memory
    than a chain per thread (the node's calls are microseconds long). Attributes read
    through; ``chain`` is the chain itself, for single-threaded use.
    """

    def __init__(self, chain: RobotChain) -> None:
        """Share ``chain``."""
        self.chain = chain
        self._lock = threading.Lock()

    def __getattr__(self, name: str):
        """Return the chain's attribute; a method comes wrapped in the lock."""
        value = getattr(self.chain, name)
        if not callable(value):
            return value

        @functools.wraps(value)
        def locked(*args, **kwargs):
            with self._lock:
                return value(*args, **kwargs)

        return locked

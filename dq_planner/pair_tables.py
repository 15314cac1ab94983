# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Joint-space tables of self pairs two joints apart: a lower bound of their distance per cell.

Two bodies with two joints between them (a Panda's link5 and link7, joints 6 and 7) are
close in every configuration, and the kernel's sphere search for them was a quarter of a
check's cost (a third to a half on mesh robots). Their relative placement depends on those
two joints alone, so their sphere distance is a function on the rectangle of the two joints'
limits: tabulated once per robot on a grid, each cell holds the distance at its centre less
how far any of the moving body's spheres can move within the cell (a revolute joint moves a
point at most its distance from the axis per radian, a prismatic joint its own travel): a
lower bound of the distance over the whole cell. A configuration whose cell clears the pair
is cleared without the search; any other is searched as before
(:meth:`~dq_planner.collision_kernel.SphereKernel.use_tables`). Bodies a joint outside the
chain moves (fingers) are not tabulated: they move with the robot's state.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, replace
import hashlib
from pathlib import Path
import threading

from dq_planner.collision_kernel import SphereKernel
from dq_planner.robot import RobotChain
from dq_planner.sphere_fit import cache_directory, keep_arrays, kept_arrays, Spheres
import numpy as np
import pinocchio as pin


# Largest motion of a sphere from a cell's centre, per joint [m]: cells are made that
# fine, within CELLS per joint.
CELL_MOTION = 1e-3
CELLS = (16, 256)
# Largest motion of a sphere within a cell at the most cells [m]: a pair with a longer
# lever (a UR5's upper arm about its shoulder: 27 mm) gets no table.
MAX_MOTION = 0.01
# Largest bound a table holds [m]: clearances asked of the kernel are below it (the
# planning distance, 5.5 mm; the dampers' influence distance, 5 cm); a larger cap finds
# no table bound clearing it, and the pair is searched.
TABLE_CAP = 0.03
# A bound is kept in a byte, rounded down to a multiple of UNIT [m].
UNIT = TABLE_CAP / 255
# Cells per side of the blocks bounded first.
BLOCK = 8
# Fewest of a table's cells that must clear the planning distance for it to be kept: a
# table that seldom clears costs its lookups and its share of the processor's cache.
USEFUL = 0.25
# Tables made or read in this process, by what they are made of (the MEMORY latest): the
# tests and a node's reloads build the same robot again. Made ones are also kept on disk
# (beside the sphere fits), each with a checksum of what it is and holds.
MEMORY = 64
FIELDS = ('codes', 'fine', 'joints', 'low', 'step', 'motion')
_memory: OrderedDict[str, PairTable | None] = OrderedDict()
_memory_lock = threading.Lock()


@dataclass(frozen=True)
class PairTable:
    """A self pair's lower bounds [m, before padding] on a grid of its two joints."""

    pair: int  # index of the pair among the robot's self pairs (and every scene's pairs)
    joints: tuple[int, int]  # model joints (1-based), the nearer the pair's first body first
    low: tuple[float, float]  # where each joint's first cell starts [rad or m]
    step: tuple[float, float]  # cell widths [rad or m]
    codes: np.ndarray  # (cells of the first joint, cells of the second), bytes: the
    fine_codes: np.ndarray  # spheres' and the fine twins' bounds in UNIT (0: none)
    motion: float  # the most a sphere moves from a cell's centre within it [m]

    @property
    def bounds(self) -> np.ndarray:
        """The spheres' bounds [m] (-inf for none)."""
        return np.where(self.codes > 0, self.codes * UNIT, -np.inf)

    @property
    def fine_bounds(self) -> np.ndarray:
        """The fine twins' bounds [m] (-inf for none)."""
        return np.where(self.fine_codes > 0, self.fine_codes * UNIT, -np.inf)


def pair_tables(kernel: SphereKernel, model: pin.Model, chain: RobotChain,
                self_pairs: list[tuple[int, int]], joint_of: list[int], fixed: list[bool],
                spheres: dict[int, list[Spheres]], clearance: float) -> list[PairTable]:
    """Return the tables of the self pairs two joints apart that often clear ``clearance``.

    ``kernel``'s first pairs are ``self_pairs`` (body indices); ``joint_of`` is each body's
    model joint, ``fixed`` whether its placement in that joint's frame is the same in every
    robot state, ``spheres`` each body's sphere sets (coarse and fine) in its joint's frame;
    ``clearance`` [m, before padding]: kept are tables with at least USEFUL of their cells
    clear by it.
    """
    tables = []
    parents = model.parents
    for k, (a, b) in enumerate(self_pairs):
        if not (fixed[a] and fixed[b]):
            continue
        for near, body in ((joint_of[a], b), (joint_of[b], a)):
            far = joint_of[body]
            if far > 0 and parents[far] > 0 and parents[parents[far]] == near:
                tables.append(_remembered(kernel, model, chain, k, parents[far], far,
                                          spheres[a] + spheres[b], spheres[body]))
    return [t for t in tables
            if t is not None and np.mean(t.fine_bounds >= clearance) >= USEFUL]


def _remembered(kernel: SphereKernel, model: pin.Model, chain: RobotChain, pair: int,
                middle: int, far: int, both: list[Spheres], moving: list[Spheres]
                ) -> PairTable | None:
    """Return :func:`_table` of the pair, from memory or the cache when it was made before.

    ``both``: the pair's sphere sets (what its distance is made of), ``moving``: the second
    body's, moved by the joints.
    """
    digest = hashlib.sha256(repr((CELL_MOTION, CELLS, TABLE_CAP, BLOCK, MAX_MOTION,
                                  chain.joints[middle - 1], chain.joints[far - 1])).encode())
    for array in ([s.centres for s in both] + [s.radii for s in both]
                  + [model.jointPlacements[j].homogeneous for j in (middle, far)]
                  + [_axis(model, j) for j in (middle, far)]):
        digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(repr(np.shape(array)).encode())
    key = digest.hexdigest()
    with _memory_lock:
        if key in _memory:
            _memory.move_to_end(key)
            kept = _memory[key]
            return None if kept is None else replace(kept, pair=pair)
    path = cache_directory() / f'table-{key}.npz'
    table = _from_file(path, key, pair)
    if table is None:
        table = _table(kernel, model, chain, pair, middle, far,
                       np.vstack([s.centres for s in moving]))
        if table is not None:
            _to_file(path, key, table)
    with _memory_lock:
        _memory[key] = table
        if len(_memory) > MEMORY:
            _memory.popitem(last=False)
    return table


def _from_file(path: Path, key: str, pair: int) -> PairTable | None:
    """Return the table kept at ``path`` if its checksum holds, else None (made again)."""
    arrays = kept_arrays(path, key, FIELDS)
    if arrays is None or arrays['codes'].shape != arrays['fine'].shape:
        return None
    try:
        for codes in (arrays['codes'], arrays['fine']):
            codes.setflags(write=False)
        return PairTable(pair, tuple(int(j) for j in arrays['joints']),
                         tuple(float(v) for v in arrays['low']),
                         tuple(float(v) for v in arrays['step']), arrays['codes'],
                         arrays['fine'], float(arrays['motion']))
    except (ValueError, TypeError):
        return None


def _to_file(path: Path, key: str, table: PairTable) -> None:
    """Keep a table at ``path`` with its checksum (see :func:`keep_arrays`)."""
    keep_arrays(path, key, {'codes': table.codes, 'fine': table.fine_codes,
                            'joints': np.array(table.joints), 'low': np.array(table.low),
                            'step': np.array(table.step), 'motion': np.array(table.motion)})


def _table(kernel: SphereKernel, model: pin.Model, chain: RobotChain, pair: int,
           middle: int, far: int, centres: np.ndarray) -> PairTable | None:
    """Return the table of a pair whose second body the joints ``middle`` and ``far`` move.

    The second body's spheres are at ``centres`` in joint ``far``'s frame, ``middle`` is
    far's parent. None when a joint has no finite limits or a cell's motion would exceed
    MAX_MOTION.
    """
    rates = []
    for joint in (middle, far):
        kind = chain.joints[joint - 1]
        if not (np.isfinite(kind.lower) and np.isfinite(kind.upper)):
            return None
        motion = _axis(model, joint)
        if np.linalg.norm(motion[:3]) > 0:  # prismatic: every point moves as the joint
            rates.append(1.0)
        elif joint == far:  # the spheres' distance from its axis
            axis = motion[3:] / np.linalg.norm(motion[3:])
            rates.append(float(np.max(np.linalg.norm(
                centres - np.outer(centres @ axis, axis), axis=1), initial=0.0)))
        else:  # at most their distance from far's origin, plus far's from middle's
            travel = chain.joints[far - 1]
            reach = float(np.max(np.linalg.norm(centres, axis=1), initial=0.0))
            if travel.kind == 'prismatic':
                reach += max(abs(travel.lower), abs(travel.upper))
            rates.append(reach + float(np.linalg.norm(model.jointPlacements[far].translation)))
    low, step, cells = [], [], []
    for joint, rate in zip((middle, far), rates):
        kind = chain.joints[joint - 1]
        span = kind.upper - kind.lower
        cells.append(int(np.clip(np.ceil(rate * span / (2.0 * CELL_MOTION)), *CELLS)))
        low.append(float(kind.lower))
        step.append(span / cells[-1])
    middle_q = (np.asarray(chain.lower) + np.asarray(chain.upper)) / 2.0
    at = np.where(np.isfinite(middle_q), middle_q, 0.0)

    def distances(size: int, rows: np.ndarray, columns: np.ndarray, cap: float,
                  fine: bool) -> np.ndarray:
        """The pair's distance at the centres of the cells (size x size of the grid's)."""
        centres = [lo + (np.asarray(index) + 0.5) * size * width
                   for lo, width, index in zip(low, step, (rows, columns))]
        return kernel.pair_distances(pair, middle, far, np.column_stack(centres), at, cap,
                                     fine, rates)

    motion = sum(rate * width / 2.0 for rate, width in zip(rates, step))
    if motion > MAX_MOTION:
        return None
    grids = [_codes(_bounds(distances, cells, motion, fine)) for fine in (False, True)]
    return PairTable(pair, (middle, far), tuple(low), tuple(step), *grids, motion)


def _codes(bounds: np.ndarray) -> np.ndarray:
    """Return the bounds [m] as bytes: multiples of UNIT rounded down, 0 below one."""
    bounds = np.nan_to_num(bounds, nan=-np.inf)
    codes = np.floor(bounds / UNIT).clip(0, 255)
    codes -= codes * UNIT > bounds  # a product rounded up is one less
    codes = codes.clip(0, 255).astype(np.uint8)
    codes.setflags(write=False)
    return codes


def _bounds(distances, cells: list[int], motion: float, fine: bool) -> np.ndarray:
    """Return the cells' lower bounds [m] (cells) from the distances at their centres.

    ``distances(size, rows, columns, cap, fine)`` gives them at the centres of cells size
    x size of the grid's. Blocks of BLOCK x BLOCK cells first: a block clear by TABLE_CAP
    everywhere (its centre's distance less the block's motion) gives its cells TABLE_CAP
    unsearched.
    """
    block_motion = BLOCK * motion
    blocks = [-(-n // BLOCK) for n in cells]
    rows, columns = np.divmod(np.arange(blocks[0] * blocks[1]), blocks[1])
    far_blocks = (distances(BLOCK, rows, columns, TABLE_CAP + block_motion, fine)
                  >= TABLE_CAP + block_motion).reshape(blocks)
    bounds = np.full(cells, TABLE_CAP)
    rows, columns = np.divmod(np.arange(cells[0] * cells[1]), cells[1])
    near = ~far_blocks[rows // BLOCK, columns // BLOCK]
    bounds.ravel()[near] = (distances(1, rows[near], columns[near], TABLE_CAP + motion, fine)
                            - motion)
    return bounds


def _axis(model: pin.Model, joint: int) -> np.ndarray:
    """Return the joint's motion (6,) in its own frame: linear part, then angular."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    return np.asarray(data.joints[joint].S).reshape(6, -1)[:, 0].copy()


def use_tables(kernel: SphereKernel, tables: list[PairTable]) -> None:
    """Give ``kernel`` the tables (its first pairs are the tables' robot's self pairs)."""
    kernel.use_tables([t.pair for t in tables], [t.joints[0] for t in tables],
                      [t.low[0] for t in tables], [t.step[0] for t in tables],
                      [t.joints[1] for t in tables], [t.low[1] for t in tables],
                      [t.step[1] for t in tables], [t.codes for t in tables],
                      [t.fine_codes for t in tables], UNIT)

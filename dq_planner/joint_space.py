# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""A collision-free joint-space motion between two configurations.

Straight interpolation when it is clear; otherwise RRTConnect in the joint space within
the limits, compiled (:mod:`dq_planner.rrt_kernel`: OMPL's algorithm and its shortcuts,
with the collision kernel asked from C), with states checked by the same model as
everything else (a state is valid when every pair is beyond the planning distance,
``Avoidance.keep``) and its motions every COARSE_CHECK of link motion; each shortcut is
checked every CHECK_MOTION too. The path found is checked so that no link point moves more
than ``CHECK_MOTION`` between checks; when the coarser checks missed a near contact, the
search runs again with every motion it tries checked that way (slower, so only then).
The path handed back is interpolated so that no joint moves more than ``MAX_JOINT_STEP``
between points.
"""

from __future__ import annotations

from collections.abc import Callable
import secrets
import time

from dq_planner import rrt_kernel
from dq_planner.planner import Avoidance
from dq_planner.robot import RobotChain
import numpy as np


# Largest joint change between consecutive points of a joint-space path [rad or m].
MAX_JOINT_STEP = 0.05
# Farthest any link point moves between two collision checks of a straight segment [m].
CHECK_MOTION = 0.01
# Link motion between two checked states of a motion the search tries [m]: OMPL's default
# resolution here was about as coarse.
COARSE_CHECK = 4 * CHECK_MOTION
# How far a tree grows at once, as a share of the joint space's extent (OMPL's default).
REACH_SHARE = 0.2
# Share of the remaining budget the shortcuts may take [-].
SIMPLIFY_SHARE = 0.3
# Goal configurations tried with a straight motion before the sampling planner.
STRAIGHT_TRIES = 2


def densify(states: np.ndarray, max_step: float = MAX_JOINT_STEP) -> np.ndarray:
    """Return the polyline through ``states`` (k, dof) with joint steps of at most max_step."""
    out = [states[0]]
    for a, b in zip(states[:-1], states[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / max_step)))
        out += [a + (b - a) * (k / n) for k in range(1, n + 1)]
    return np.array(out)


def segment_is_clear(avoidance: Avoidance, a: np.ndarray, b: np.ndarray) -> bool:
    """Return whether the straight segment a -> b keeps every pair beyond Avoidance.keep.

    Checked at points so close that no link point moves more than CHECK_MOTION between them
    (by conservative advancement: :meth:`CollisionScene.first_closer`).
    """
    return path_is_clear(avoidance, np.array([a, b]))


def path_is_clear(avoidance: Avoidance, path: np.ndarray, within: float | None = None) -> bool:
    """Return whether every straight segment of ``path`` keeps every pair ``within`` apart.

    ``within`` [m] defaults to the planning distance, ``Avoidance.keep``; each segment is
    checked as :func:`segment_is_clear` checks one, all of them in one pass.
    """
    safety = avoidance.keep if within is None else within
    if len(path) < 2:
        return avoidance.scene.first_closer(path, np.zeros(path.shape[1]), safety) is None
    steps = np.diff(path, axis=0)
    counts = np.maximum(1, np.ceil(np.abs(steps) @ avoidance.scene.motion_rates
                                   / CHECK_MOTION)).astype(int)
    index = np.repeat(np.arange(len(counts)), counts)
    fraction = np.concatenate([np.arange(n) for n in counts]) / counts[index]
    samples = np.vstack((path[index] + fraction[:, None] * steps[index], path[-1:]))
    joint_steps = (np.abs(steps) / counts[:, None]).max(axis=0)
    return avoidance.scene.first_closer(samples, joint_steps, safety) is None


def shortcut(avoidance: Avoidance, path: np.ndarray,
             should_stop: Callable[[], bool] | None = None) -> np.ndarray:
    """Return the indices of ``path``'s points (k, dof) that straight segments join clear.

    Greedy from the start: each point kept is joined to the farthest later point whose
    straight joint segment keeps every pair beyond the planning distance, found by bisection
    over the points (the segment to the next point is the path's own, assumed clear), each
    candidate checked as :func:`segment_is_clear` checks one. ``should_stop`` returning
    True keeps the rest of the path as it is. Every joined segment is one of the checked
    ones; the path's own points in between are dropped.
    """
    kept = [0]
    last = len(path) - 1
    while kept[-1] < last:
        if should_stop is not None and should_stop():
            return np.concatenate((kept, np.arange(kept[-1] + 1, last + 1)))
        if segment_is_clear(avoidance, path[kept[-1]], path[last]):
            kept.append(last)
            break
        low, high = kept[-1] + 1, last - 1
        while low < high:
            middle = (low + high + 1) // 2
            if segment_is_clear(avoidance, path[kept[-1]], path[middle]):
                low = middle
            else:
                high = middle - 1
        kept.append(low)
    return np.array(kept)


def joint_motion(chain: RobotChain, q_start: np.ndarray, goals: np.ndarray,
                 avoidance: Avoidance | None, budget: float,
                 should_stop: Callable[[], bool] | None = None
                 ) -> tuple[np.ndarray | None, str]:
    """Return (path (k, dof) from q_start to one of ``goals`` or None, how or why not).

    ``goals`` (n, dof), nearest first: configurations of the same tip pose (the turns of
    :meth:`RobotChain.equivalent_configurations`). The first STRAIGHT_TRIES are tried
    straight; then RRTConnect grows towards all of them. ``budget`` [s] bounds the
    sampling planner; ``should_stop`` returning True stops it.
    """
    goals = np.atleast_2d(goals)
    for goal in goals[:STRAIGHT_TRIES]:
        if avoidance is None or segment_is_clear(avoidance, q_start, goal):
            return densify(np.array([q_start, goal])), 'straight in joint space'
    started = time.perf_counter()
    states = rrt_connect(chain, q_start, goals, avoidance, budget, should_stop)
    strict = states is not None and not path_is_clear(avoidance, states)
    if strict:
        remaining = budget - (time.perf_counter() - started)
        states = (rrt_connect(chain, q_start, goals, avoidance, remaining, should_stop,
                              strict=True) if remaining > 0 else None)
        if states is not None and not path_is_clear(avoidance, states):
            return None, 'the joint path failed its collision check after simplification'
    if states is None:
        return None, (f'RRTConnect found no collision-free joint path within '
                      f'{budget:.3g} s' + ('; its first path came closer than the safety '
                                           'distance between its checks' if strict else ''))
    how = ' with every motion checked, its first path too close' if strict else ''
    return densify(states), (f'RRTConnect in joint space{how}, simplified to {len(states)} '
                             f'states in {time.perf_counter() - started:.3g} s')


def search_bounds(chain: RobotChain, q_start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (low, high) (dof,) of the joint space searched [rad or m].

    The limits; a continuous joint's: one turn either way of q_start.
    """
    low, high = chain.lower.astype(float), chain.upper.astype(float)
    continuous = ~np.isfinite(low)
    q = np.asarray(q_start, dtype=float)
    low[continuous], high[continuous] = q[continuous] - np.pi, q[continuous] + np.pi
    return low, high


def rrt_connect(chain: RobotChain, q_start: np.ndarray, goals: np.ndarray,
                avoidance: Avoidance, budget: float,
                should_stop: Callable[[], bool] | None, strict: bool = False
                ) -> np.ndarray | None:
    """Return RRTConnect's shortcut states from q_start to any of ``goals``, or None.

    Compiled (:func:`dq_planner.rrt_kernel.rrt_connect`), within the joint limits (a
    continuous joint: one turn either way of the start), growing by REACH_SHARE of the
    space's extent as OMPL's RRTConnect does. Motions are checked every COARSE_CHECK of
    link motion; ``strict`` checks them every CHECK_MOTION instead, at the states
    :func:`path_is_clear` checks. Each search draws its own seed, as OMPL's do.
    """
    low, high = search_bounds(chain, q_start)
    scene, within = avoidance.scene, avoidance.keep
    states, _ = rrt_kernel.rrt_connect(
        scene.kernel, lambda q: scene.is_clear(q, within), within, q_start, goals, low, high,
        scene.motion_rates, CHECK_MOTION if strict else COARSE_CHECK, CHECK_MOTION,
        REACH_SHARE * float(np.linalg.norm(high - low)), time.perf_counter() + budget,
        SIMPLIFY_SHARE, should_stop, secrets.randbits(64))
    return states

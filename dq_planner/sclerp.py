# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Screw linear interpolation (ScLERP) of unit dual quaternions.

``sclerp(a, b, tau) = a (a^-1 b)^tau`` moves along the single screw that takes pose a to
pose b, with a constant twist in tau. ``a^-1 b`` is put on the shortest path (non-negative
real scalar) before the power, since ``D`` and ``-D`` are the same relative pose.
"""

import numpy as np

from dq_planner.dual_quaternion import DualQuaternion


def relative_screw(a: DualQuaternion, b: DualQuaternion) -> DualQuaternion:
    """Return ``a^-1 b`` on the shortest path (real scalar >= 0); a, b unit."""
    d = a.conjugate() * b
    return -d if d.real[0] < 0.0 else d


def sclerp(a: DualQuaternion, b: DualQuaternion, tau: float) -> DualQuaternion:
    """Return the pose a fraction ``tau`` in [0, 1] along the screw from a to b."""
    return a * relative_screw(a, b).power(tau)


def screw_path(a: DualQuaternion, b: DualQuaternion, samples: int) -> list[DualQuaternion]:
    """Return ``samples`` (>= 2) poses evenly spaced in tau along the screw from a to b."""
    if samples < 2:
        raise ValueError(f'screw_path needs at least 2 samples, got {samples}')
    twist = relative_screw(a, b).log()
    return [a * DualQuaternion.exp(tau * twist) for tau in np.linspace(0.0, 1.0, samples)]

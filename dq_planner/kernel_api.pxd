# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
# The collision kernel's C entry point for compiled planners: SphereKernel.state_below()
# returns a capsule named b'dq_planner.collision_kernel.StateBelow' holding a StateBelow.

# The first pair of ``kernel`` (a SphereKernel) whose bound at the configuration q (dof,)
# may be below cap [m], or -1 when every pair is clear by cap.
ctypedef int (*StateBelow)(object kernel, const double* q, double cap) noexcept

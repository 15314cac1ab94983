# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The loaded robot: its chain, collision geometry, acceleration limits and core processes.

The core runs in child processes (:mod:`dq_planner.core_process`), forked by one warm
server (:mod:`dq_planner.core_server`): one plans goal_pose, one serves compute_ik, one
serves plan_to_pose and plan_cartesian_path, so that planning neither competes with the
executor for the interpreter nor delays the other services.
Frame conversions run in the node, each executor thread with its own clone of the chain
(Pinocchio's Data is scratch that every kinematics call writes).
"""

from __future__ import annotations

import threading

from dq_planner.collision import CollisionScene, RobotGeometry
from dq_planner.core_process import CoreProcess
from dq_planner.core_server import CoreProcessError, CoreServer
from dq_planner.robot import RobotChain
from dq_planner.scene import PlanningScene
import numpy as np


# Which core process serves each kind of work.
CORE_OF_ROLE = {'goal': 'goal', 'ik': 'ik', 'plan': 'plan', 'cartesian': 'plan'}


class RobotRuntime:
    """A robot with its core processes running; fixed once built."""

    def __init__(self, chain: RobotChain, accelerations: np.ndarray,
                 geometry: RobotGeometry, server: CoreServer) -> None:
        """Load the robot into ``server`` and fork the core processes from it.

        Raises CoreProcessError (every child stopped again) when they cannot start.
        ``accelerations`` are the per-joint acceleration limits [rad/s^2 or m/s^2].
        """
        self._chain, self.accelerations, self.geometry = chain, accelerations, geometry
        self._local = threading.local()
        server.load(chain, geometry)
        cores = {name: CoreProcess(server, name) for name in set(CORE_OF_ROLE.values())}
        try:
            for core in cores.values():
                core.wait_ready()
        except CoreProcessError:
            for core in cores.values():
                core.close()
            raise
        self._cores = cores

    @property
    def pids(self) -> dict[str, int | None]:
        """The process id of each core process, by name."""
        return {name: core.pid for name, core in sorted(self._cores.items())}

    @property
    def chain(self) -> RobotChain:
        """This thread's own clone of the chain."""
        local = getattr(self._local, 'chain', None)
        if local is None:
            local = self._local.chain = self._chain.clone()
        return local

    def collision_scene(self, scene: PlanningScene) -> CollisionScene:
        """Return this thread's collision queries in ``scene`` (rebuilt when it changes)."""
        cached = getattr(self._local, 'scene', None)
        if cached is None or cached[0] != scene:
            cached = self._local.scene = scene, self.geometry.scene(scene)
        return cached[1]

    def core(self, role: str) -> CoreProcess:
        """Return the core process serving ``role`` (goal, ik, plan or cartesian)."""
        return self._cores[CORE_OF_ROLE[role]]

    def close(self) -> None:
        """Stop the core processes."""
        for core in self._cores.values():
            core.close()

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The loaded robot: its chain, collision geometry, acceleration limits and core processes.

The core runs in child processes (:mod:`dq_planner.core_process`), forked by one warm
server (:mod:`dq_planner.core_server`): one plans goal_pose, one serves compute_ik, one
serves plan_to_pose and plan_cartesian_path, so that planning neither competes with the
executor for the interpreter nor delays the other services.
Frame conversions run in the node on one chain whose calls hold a lock (Pinocchio's Data
is scratch that every kinematics call writes; a clone per executor thread cost 0.25 MiB
each); the contract's collision queries are lent from a small pool, as many as run at once.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import threading

from dq_planner.collision import CollisionScene, RobotGeometry
from dq_planner.core_process import CoreProcess
from dq_planner.core_server import CoreProcessError, CoreServer
from dq_planner.robot import RobotChain, SharedChain
from dq_planner.scene import PlanningScene
import numpy as np


# Which core process serves each kind of work.
CORE_OF_ROLE = {'goal': 'goal', 'ik': 'ik', 'plan': 'plan', 'cartesian': 'plan'}
# Collision queries kept between checks (each about 0.55 MiB on the shipped Panda; one
# per executor thread, as before, could hold 11 MiB for the 20 threads).
KEPT_SCENES = 2


class RobotRuntime:
    """A robot with its core processes running; fixed once built."""

    def __init__(self, chain: RobotChain, accelerations: np.ndarray,
                 geometry: RobotGeometry, server: CoreServer) -> None:
        """Load the robot into ``server`` and fork the core processes from it.

        Raises CoreProcessError (every child stopped again) when they cannot start.
        ``accelerations`` are the per-joint acceleration limits [rad/s^2 or m/s^2].
        """
        self.accelerations, self.geometry = accelerations, geometry
        self._shared = SharedChain(chain)
        self._scenes_lock = threading.Lock()
        self._kept_scenes: list[tuple[PlanningScene, CollisionScene]] = []
        server.load(chain, geometry)
        # The empty scene's queries, kept for the first checks (its kernel also groups the
        # robot's spheres, which every later scene's reuses: 25 ms less for the first).
        self._kept_scenes.append((PlanningScene(), geometry.scene(PlanningScene())))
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
        """The chain, safe to call from any thread (a SharedChain)."""
        return self._shared

    @contextmanager
    def collision_scene(self, scene: PlanningScene) -> Iterator[CollisionScene]:
        """Lend collision queries in ``scene`` for one check (built unless one is kept)."""
        with self._scenes_lock:
            kept = self._kept_scenes
            index = next((i for i, (made_in, _) in enumerate(kept) if made_in == scene), None)
            queries = kept.pop(index)[1] if index is not None else None
        if queries is None:
            queries = self.geometry.scene(scene)
        try:
            yield queries
        finally:
            with self._scenes_lock:
                self._kept_scenes = [*self._kept_scenes, (scene, queries)][-KEPT_SCENES:]

    def core(self, role: str) -> CoreProcess:
        """Return the core process serving ``role`` (goal, ik, plan or cartesian)."""
        return self._cores[CORE_OF_ROLE[role]]

    def close(self) -> None:
        """Stop the core processes."""
        for core in self._cores.values():
            core.close()

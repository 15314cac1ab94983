# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The robot a node params file names, for the tools that run without ROS."""

from __future__ import annotations

from pathlib import Path

from dq_planner.collision import RobotGeometry
from dq_planner.config import TimingConfig
from dq_planner.robot import load_chain, RobotChain
from dq_planner.timing import acceleration_limits
import numpy as np
import yaml


def read_parameters(params_file: Path) -> dict:
    """Return the ``ros__parameters`` of the first node in a ROS 2 params file."""
    document = yaml.safe_load(Path(params_file).read_text())
    return next(iter(document.values()))['ros__parameters']


def chain_from_params_file(params_file: Path) -> tuple[RobotChain, np.ndarray]:
    """Return (chain, per-joint acceleration limits) of a params file.

    A relative ``urdf_path`` is taken relative to the package (the file's parent folder's
    parent, as for config/panda.yaml and urdf/panda.urdf).
    """
    params = read_parameters(params_file)
    urdf = Path(params['urdf_path'])
    if not urdf.is_absolute():
        urdf = Path(params_file).resolve().parents[1] / urdf
    chain = load_chain(urdf, params['base_link'], params['tip_link'])
    default = params.get('timing.default_acceleration_limit',
                         TimingConfig().default_acceleration_limit)
    return chain, acceleration_limits(chain.dof, params.get('acceleration_limits', []), default)


def geometry_from_params_file(params_file: Path, chain: RobotChain) -> RobotGeometry:
    """Return the collision geometry of a params file's robot, with its SRDF pairs."""
    params = read_parameters(params_file)
    srdf = ''
    if params.get('srdf_path'):
        path = Path(params['srdf_path'])
        if not path.is_absolute():
            path = Path(params_file).resolve().parents[1] / path
        srdf = path.read_text(encoding='utf-8')
    return RobotGeometry(chain, srdf_xml=srdf)

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Where a URDF's collision meshes are found: ROS package directories, this package's own.

A ``package://`` URI names a ROS package; ROS tools look packages up on
``AMENT_PREFIX_PATH`` and ``ROS_PACKAGE_PATH``, and so does this module. The shipped robots'
meshes are this package's, found in a checkout or an install without a ROS environment.
"""

from __future__ import annotations

import os
from pathlib import Path
import re

from dq_planner.errors import UrdfError
from lxml import etree


_PACKAGE_URI = re.compile(r'^package://([^/]+)/(.*)$')
# This package's own meshes (the shipped Panda's) are found without a ROS environment too:
# at a checkout's root, or in the share of the prefix this module is installed in.
OWN_PACKAGE = 'dq_planner'
_HERE = Path(__file__).resolve()
_OWN_ROOTS = [_HERE.parents[1]]  # a checkout: <root>/dq_planner/mesh_files.py
if len(_HERE.parents) > 4:  # an install: <prefix>/lib/pythonX.Y/site-packages/dq_planner/
    _OWN_ROOTS.append(_HERE.parents[4] / 'share' / OWN_PACKAGE)


def package_directories(environ: dict[str, str] | None = None) -> list[str]:
    """Return the directories holding ROS packages, as ROS tools look them up.

    ``<prefix>/share`` for each prefix on ``AMENT_PREFIX_PATH``, then each entry of
    ``ROS_PACKAGE_PATH`` and its parent (an entry may be a package or hold packages).
    """
    environ = os.environ if environ is None else environ
    found = [str(Path(p) / 'share') for p in environ.get('AMENT_PREFIX_PATH', '').split(':')
             if p]
    for entry in filter(None, environ.get('ROS_PACKAGE_PATH', '').split(':')):
        found += [entry, str(Path(entry).parent)]
    return found


def with_own_meshes(urdf_xml: str, package_dirs: list[str]) -> str:
    """Return the URDF with ``package://dq_planner/`` made a path when no package dir has it.

    With a ROS environment the package's share is on AMENT_PREFIX_PATH; without one, a
    checkout holds the same files at its root and an install in its prefix's share.
    """
    prefix = f'package://{OWN_PACKAGE}/'
    if prefix not in urdf_xml or any((Path(d) / OWN_PACKAGE).is_dir() for d in package_dirs):
        return urdf_xml
    for root in _OWN_ROOTS:
        if (root / 'urdf' / 'meshes').is_dir():
            return urdf_xml.replace(prefix, f'{root}/')
    return urdf_xml


def check_meshes(urdf_xml: str, package_dirs: list[str]) -> None:
    """Raise UrdfError naming the file and package of a collision mesh that cannot be found."""
    root = etree.fromstring(urdf_xml.encode('utf-8'))
    for mesh in root.iterfind('link/collision/geometry/mesh'):
        uri = mesh.get('filename', '')
        match = _PACKAGE_URI.match(uri)
        if match:
            package, relative = match.groups()
            roots = [Path(d) / package for d in package_dirs if (Path(d) / package).is_dir()]
            if not roots:
                raise UrdfError(f'collision mesh {uri}: package {package!r} is not found on '
                                f'AMENT_PREFIX_PATH or ROS_PACKAGE_PATH')
            if not any((r / relative).is_file() for r in roots):
                raise UrdfError(f'collision mesh {uri}: no file {relative!r} in package '
                                f'{package!r} ({", ".join(str(r) for r in roots)})')
        elif not Path(uri.removeprefix('file://')).is_file():
            raise UrdfError(f'collision mesh {uri}: file not found')

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The README's install line for a ROS 2 workspace names everything the package imports."""

import ast
import re
import sys

from ros_harness import ROOT

# Import name -> PyPI distribution, for those whose names differ or that come with another.
DISTRIBUTION = {'pinocchio': 'pin', 'coal': 'pin', 'yaml': 'pyyaml', 'mpl_toolkits': 'matplotlib'}
# What ROS 2 Jazzy itself provides (rosdep keys of package.xml, or part of rclpy).
FROM_ROS = {'rclpy', 'ament_index_python', 'builtin_interfaces', 'geometry_msgs', 'nav_msgs',
            'rcl_interfaces', 'sensor_msgs', 'shape_msgs', 'std_msgs', 'trajectory_msgs',
            'visualization_msgs', 'action_msgs', 'yaml', 'dq_planner', 'dq_planner_interfaces',
            'numpy', 'libc'}  # numpy: python3-numpy; libc: a Cython cimport


def imported_modules() -> set[str]:
    """Every top-level module that dq_planner's own files import."""
    names = set()
    for path in (ROOT / 'dq_planner').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split('.')[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != '__future__'}


def test_the_workspace_install_line_names_every_runtime_requirement():
    readme = (ROOT / 'README.md').read_text()
    line = re.search(r'^pip install (.*?)\s+#', readme, re.MULTILINE)
    assert line, 'no pip install line in the README'
    named = set(line.group(1).split())
    needed = {DISTRIBUTION.get(m, m) for m in imported_modules() - FROM_ROS} | {'cython'}
    assert needed - named == set(), f'the README pip line misses {sorted(needed - named)}'
    requirements = (ROOT / 'requirements.txt').read_text()
    for name in needed:
        assert re.search(rf'^{name}==', requirements, re.MULTILINE | re.IGNORECASE), name

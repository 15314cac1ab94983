# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""The launch files are installed where ros2 launch looks, and name what they promise.

``launch`` is not on PyPI, so they cannot run here; what can be checked without it is.
"""

import ast

from conftest import ROOT
import pytest


SHARE = ROOT / 'install/dq_planner/share/dq_planner'


def calls(path, name):
    """The calls to ``name`` in a Python file, as AST nodes."""
    tree = ast.parse(path.read_text())
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, 'id', None) == name]


@pytest.mark.parametrize('name', ['dq_planner.launch.py', 'two_arms.launch.py'])
def test_launch_files_are_installed_to_the_share_directory(name):
    installed = SHARE / 'launch' / name
    assert installed.read_text() == (ROOT / 'launch' / name).read_text()
    tree = ast.parse(installed.read_text())  # valid Python, with what ros2 launch calls
    assert [node.name for node in tree.body if isinstance(node, ast.FunctionDef)] == [
        'generate_launch_description']


def test_the_node_launch_file_takes_the_params_file_and_the_namespace():
    path = ROOT / 'launch/dq_planner.launch.py'
    declared = [call.args[0].value for call in calls(path, 'DeclareLaunchArgument')]
    assert declared == ['params_file', 'namespace']
    node, = calls(path, 'Node')
    keywords = {k.arg: k.value for k in node.keywords}
    assert keywords['executable'].value == 'dq_planner_node'
    assert keywords['name'].value == 'dq_planner'
    # the default params file is the shipped Panda's, which matches any namespace
    assert 'panda.yaml' in ast.unparse(calls(path, 'DeclareLaunchArgument')[0])
    assert (SHARE / 'config/panda.yaml').read_text().splitlines()[4] == '/**:'


def test_two_arms_use_the_shipped_files_in_two_namespaces():
    text = (ROOT / 'launch/two_arms.launch.py').read_text()
    assert "('left_arm', 'panda.yaml'), ('right_arm', 'ur5e.yaml')" in text

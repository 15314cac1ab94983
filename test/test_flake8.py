# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_flake8 over the package, as ROS packages run it."""

from ament_flake8.main import main_with_errors
from conftest import ROOT
import pytest


@pytest.mark.linter
def test_flake8(monkeypatch):
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=['dq_planner', 'test', 'bench', 'launch', 'setup.py'])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)

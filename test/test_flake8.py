# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_flake8 over the package, as ROS packages run it, in this process."""

from pathlib import Path

import ament_flake8
from ament_flake8.main import main_with_errors
from conftest import ROOT
import pytest


@pytest.mark.linter
def test_flake8(monkeypatch, tmp_path):
    # ament_flake8's own settings, with flake8's checks in this process: its default runs
    # them in a pool forked from the test process, whose DDS and executor threads may hold
    # a lock at the fork; a child then waits on it for ever (seen after the node tests).
    settings = Path(ament_flake8.__file__).parent / 'configuration/ament_flake8.ini'
    config = tmp_path / 'flake8.ini'
    config.write_text(settings.read_text() + 'jobs = 1\n')
    monkeypatch.chdir(ROOT)
    rc, errors = main_with_errors(argv=['--config', str(config), 'dq_planner', 'test', 'bench',
                                        'launch', 'setup.py'])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)

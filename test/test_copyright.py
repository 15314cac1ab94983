# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Every source file carries the copyright and license lines (ament_copyright is not on PyPI)."""

from conftest import ROOT
import pytest


HEADER = ('Copyright 2026 The dq_planner Authors', 'SPDX-License-Identifier: Apache-2.0')
SOURCES = ('dq_planner/*.py', 'dq_planner/ros/*.py', 'test/*.py', 'bench/*.py', 'scripts/*.sh',
           'setup.py', 'env.sh', 'Makefile', '.ci/run', 'dq_planner_interfaces/CMakeLists.txt',
           'urdf/*.urdf', 'launch/*.launch.py')


@pytest.mark.linter
def test_every_source_file_has_the_header():
    files = sorted({path for pattern in SOURCES for path in ROOT.glob(pattern)})
    assert len(files) > 20
    missing = [str(path.relative_to(ROOT)) for path in files
               if not all(line in '\n'.join(path.read_text().splitlines()[:6]) for line in HEADER)]
    assert not missing, f'files without the copyright header: {missing}'

# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_pep257 (docstring conventions) over the package."""

from ament_pep257.main import main
from conftest import ROOT
import pytest


@pytest.mark.linter
def test_pep257(monkeypatch):
    monkeypatch.chdir(ROOT)
    # Google-style docstrings (see STYLE.md); D107: the class docstring covers __init__.
    argv = ['dq_planner', 'bench', 'launch', 'setup.py', '--convention', 'google',
            '--add-ignore', 'D107']
    assert main(argv=argv) == 0, 'found docstring style errors'

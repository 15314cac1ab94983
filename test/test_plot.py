# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""dq_planner_plot writes a picture of a real plan, from a params file or a saved plan."""

import json
import subprocess
import sys

from conftest import ROOT
from dq_planner.plot import main
import numpy as np


def test_plot_from_params_file_and_from_a_saved_plan(tmp_path):
    picture, saved = tmp_path / 'plan.png', tmp_path / 'plan.json'
    code = main(['--params-file', str(ROOT / 'config/panda.yaml'), '--goal', '0.45', '0.25',
                 '0.3', '0', '1', '0', '0', '-o', str(picture), '--save', str(saved)])
    assert code == 0
    assert picture.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and picture.stat().st_size > 50_000
    plan = json.loads(saved.read_text())
    assert plan['success'] and len(plan['times']) == len(plan['positions']) > 2
    assert np.allclose(plan['tip_poses'][-1][:3], [0.45, 0.25, 0.3], atol=1e-4)
    again = tmp_path / 'again.png'
    assert main(['--plan', str(saved), '-o', str(again)]) == 0 and again.stat().st_size > 50_000


def test_an_unreachable_goal_is_drawn_and_reported(tmp_path):
    picture = tmp_path / 'fail.png'
    code = main(['--params-file', str(ROOT / 'config/panda.yaml'), '--goal', '2', '0', '0.5',
                 '-o', str(picture)])
    assert code == 1 and picture.exists()


def test_a_process_that_timed_a_path_still_plots(tmp_path):
    # toppra is imported with a stand-in for matplotlib.pyplot (timing.import_toppra): a
    # process that times first and draws afterwards must get the real pyplot. Bug tried:
    # the stand-in as a plain module (no __getattr__): "module 'matplotlib.pyplot' has no
    # attribute 'switch_backend'".
    script = ('import sys\nfrom dq_planner.timing import import_toppra\nimport_toppra()\n'
              "assert type(sys.modules['matplotlib.pyplot']).__name__ == '_DeferredModule'\n"
              'from dq_planner.plot import main\nsys.exit(main(sys.argv[1:]))\n')
    picture = tmp_path / 'plan.png'
    done = subprocess.run(
        [sys.executable, '-c', script, '--params-file', str(ROOT / 'config/panda.yaml'),
         '--goal', '0.45', '0.25', '0.3', '0', '1', '0', '0', '-o', str(picture)],
        capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert picture.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

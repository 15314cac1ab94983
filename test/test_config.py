# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Settings refuse bad values with the field named."""

import dataclasses

from dq_planner import ConfigError, IkConfig, PlannerConfig, TimingConfig
from dq_planner.config import describe
import pytest


@pytest.mark.parametrize('cls, field, value, reason', [
    (PlannerConfig, 'beta', 0.0, '> 0'),
    (PlannerConfig, 'beta', 1.5, '<= 1'),
    (PlannerConfig, 'max_linear_step', -0.01, '> 0'),
    (PlannerConfig, 'position_tolerance', float('nan'), 'finite'),
    (PlannerConfig, 'max_iterations', 2.5, 'whole number'),
    (PlannerConfig, 'damping', 0.0, '> 0'),
    (IkConfig, 'timeout', 0.0, '> 0'),
    (IkConfig, 'timeout', 'fast', 'number'),
    (IkConfig, 'mode', 'quick', 'one of'),
    (IkConfig, 'random_seed', -1, '>= 0'),
    (TimingConfig, 'velocity_scaling', 1.01, '<= 1'),
    (TimingConfig, 'acceleration_scaling', True, 'number'),
])
def test_bad_values_are_refused_naming_the_field(cls, field, value, reason):
    with pytest.raises(ConfigError, match=reason) as caught:
        cls(**{field: value})
    assert caught.value.field == field


def test_every_setting_has_a_description_with_its_range():
    for cls in (PlannerConfig, IkConfig, TimingConfig):
        cls()  # the defaults pass their own checks
        for item in dataclasses.fields(cls):
            text = describe(item)
            assert len(text) > 20
            if item.metadata['unit']:
                assert f'[{item.metadata["unit"]}]' in text
    assert 'in (0.0, 1.0]' in describe(dataclasses.fields(TimingConfig)[0])

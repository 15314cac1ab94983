# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_python package of dq_planner: the core library, the node and its tools."""

from glob import glob

from setuptools import find_packages, setup


PACKAGE = 'dq_planner'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='dq_planner developers',
    maintainer_email='dev@dq-planner.invalid',
    description='Dual-quaternion (ScLERP) motion planning and IK for robot arms',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'dq_planner_node = {PACKAGE}.node:main',
            f'dq_planner_demo = {PACKAGE}.demo:main',
            f'dq_planner_plot = {PACKAGE}.plot:main',
        ],
    },
)

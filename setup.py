# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_python package of dq_planner: the core library, the node and its tools."""

from glob import glob

from setuptools import Extension, find_packages, setup


PACKAGE = 'dq_planner'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, f'{PACKAGE}.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        (f'share/{PACKAGE}/urdf', glob('urdf/*.urdf') + glob('urdf/*.srdf')),
        (f'share/{PACKAGE}/urdf/meshes/panda', glob('urdf/meshes/panda/*')),
    ],
    # The IK's inner loop, the collision bounds, the screw deviation, TOPP-RA's passes and
    # the joint-space search, compiled: see dq_planner/*.pyx.
    # setuptools runs Cython on a .pyx source at build time (not when colcon reads this
    # file's metadata).
    ext_modules=[Extension(f'{PACKAGE}.{name}', [f'{PACKAGE}/{name}.pyx'],
                           extra_compile_args=['-O3'])
                 for name in ('step_kernel', 'collision_kernel', 'polyline_kernel',
                              'topp_kernel', 'rrt_kernel')],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='dq_planner developers',
    maintainer_email='dev@dq-planner.invalid',
    description='Dual-quaternion (ScLERP) motion planning and IK for robot arms',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            f'dq_planner_node = {PACKAGE}.ros.start:main',
            f'dq_planner_demo = {PACKAGE}.ros.demo:main',
            f'dq_planner_demo_pick = {PACKAGE}.ros.demo_pick:main',
            f'dq_planner_plot = {PACKAGE}.plot:main',
            f'dq_planner_srdf = {PACKAGE}.srdf_tool:main',
        ],
    },
)

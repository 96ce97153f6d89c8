# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""ament_python packaging for anfitsmc_ros (also installable with pip into a venv)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'anfitsmc_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + PACKAGE + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + PACKAGE + '/config/campaigns', glob('config/campaigns/*.yaml')),
        ('share/' + PACKAGE + '/config/tuning', glob('config/tuning/*.yaml')),
    ],
    # The runtime set of requirements.txt (pinned there). rclpy and the message packages come
    # from ROS (package.xml) or its PyPI wheels; pip cannot tell which, so they are not listed.
    install_requires=['setuptools', 'numpy>=1.26,<3', 'numba', 'PyYAML>=6.0', 'pymavlink',
                      'pyserial', 'rosbags', 'matplotlib>=3.8,<4', 'dask[distributed]', 'cma',
                      'pandas'],
    # fly --mavlink --router mavproxy puts MAVProxy between the bridge and the vehicle.
    extras_require={'router': ['MAVProxy']},
    zip_safe=True,
    maintainer='anfitsmc_ros maintainers',
    maintainer_email='maintainers@anfitsmc-ros.dev',
    description='ANFITSMC quadcopter control for ROS 2 Jazzy: controller, plant simulator, '
                'MAVLink bridge, flight recording and reports.',
    license='Apache-2.0',
    tests_require=['pytest', 'pytest-xdist', 'hypothesis', 'mcap', 'mcap-ros2-support'],
    entry_points={
        'console_scripts': [
            'controller = anfitsmc_ros.nodes.controller:main',
            'plant_sim = anfitsmc_ros.nodes.plant_sim:main',
            'reference = anfitsmc_ros.nodes.reference:main',
            'mavlink_bridge = anfitsmc_ros.nodes.mavlink_bridge:main',
            'mavlink_vehicle_sim = anfitsmc_ros.mavlink.vehicle_sim:main',
            'recorder = anfitsmc_ros.nodes.recorder:main',
            'fly = anfitsmc_ros.fly:main',
            'sim = anfitsmc_ros.sim:main',
            'report = anfitsmc_ros.report:main',
            'campaign = anfitsmc_ros.campaign.cli:main',
        ],
    },
)

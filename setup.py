"""Packaging for quad_smc_nn (ament_python; also installable with pip)."""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'quad_smc_nn'
here = os.path.dirname(os.path.abspath(__file__))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'benchmarks', 'benchmarks.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # Relative paths (setuptools requires them); an empty glob installs nothing.
        ('share/' + package_name + '/config',
         sorted(os.path.relpath(p, here) for p in glob(os.path.join(here, 'config', '*.yaml')))
         + ['config/sros2_policy.xml']
         + ['quad_smc_nn/ros/fastdds_profile.xml']),
    ],
    package_data={'quad_smc_nn.ros': ['fastdds_profile.xml']},
    install_requires=['setuptools'],
    # The Ray engine of campaigns (--engine ray); requirements-dev.txt installs it too.
    extras_require={'ray': ['ray==2.61.0']},
    zip_safe=True,
    maintainer='quad_smc_nn maintainers',
    maintainer_email='maintainer@example.com',
    description='Quadrotor SMC / SMC-NN controller, simulator and study as a ROS 2 graph.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'quad_sim_node = quad_sim_node.node:main',
            'trajectory_node = trajectory_node.node:main',
            'smc_nn_controller_node = smc_nn_controller_node.node:main',
            'quad_study = bringup_scripts.entry:quad_study',
            'mcap_recorder_node = mcap_recorder_node.node:main',
            'live_view_node = live_view_node.node:main',
            'quad_bag = bringup_scripts.bag:main',
            'quad_bringup = bringup_scripts.entry:quad_bringup',
            'quad_eval = bringup_scripts.entry:quad_eval',
            'quad_tune = bringup_scripts.entry:quad_tune',
        ],
        # The controllers, registered as another package's are (docs/plugins.md).
        'quad_smc_nn.controllers': [
            'smc = quad_smc_nn.core.controllers:SMC',
            'smc_nn = quad_smc_nn.core.controllers:SMC_NN',
            'pid = quad_smc_nn.core.controllers:PID',
            'ismc_adaptive = quad_smc_nn.core.controllers:ISMC_A',
        ],
        'quad_smc_nn.trajectories': [
            'circle = quad_smc_nn.core.trajectories:Circle',
            'spiral = quad_smc_nn.core.trajectories:Spiral',
            'lemniscate = quad_smc_nn.core.trajectories:Lemniscate',
            'hover = quad_smc_nn.core.trajectories:Hover',
        ],
    },
)

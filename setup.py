"""ament_python packaging for mr_halfcar_ros.

Runtime dependencies are NOT listed in install_requires: on a ROS 2 install colcon/rosdep
supply them (package.xml); in a plain venv requirements.txt (pinned, Jazzy) does.
"""
from glob import glob

from setuptools import find_packages, setup

package_name = 'mr_halfcar_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/msg_configs',
         sorted(glob('msg_configs/*.yaml') + glob('msg_configs/*.xml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=[],
    zip_safe=True,
    maintainer='mr_halfcar_ros developers',
    maintainer_email='dev@mr-halfcar.local',
    description='Semi-active MR-damper half-car suspension controller on ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'mr-halfcar-sweep = mr_halfcar_ros.offline.sweep:main',
            'mr-halfcar-plant = mr_halfcar_ros.nodes.plant_node:main',
            'plant = mr_halfcar_ros.nodes.plant_node:main',
            'mr-halfcar-controller = mr_halfcar_ros.nodes.controller_node:main',
            'controller = mr_halfcar_ros.nodes.controller_node:main',
            'mr-halfcar-recorder = mr_halfcar_ros.nodes.recorder_node:main',
            'recorder = mr_halfcar_ros.nodes.recorder_node:main',
            'mr-halfcar-run = mr_halfcar_ros.nodes.graph:main',
            'mr-halfcar-analyze = mr_halfcar_ros.offline.analyze:main',
            'mr-halfcar-reproduce = mr_halfcar_ros.offline.reproduce:main',
            'mr-halfcar-tune = mr_halfcar_ros.offline.tune:main',
            'mr-halfcar-montecarlo = mr_halfcar_ros.offline.montecarlo.cli:main',
        ],
    },
)

"""Setup script of the ament_python package spejbl_gait_planner."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'spejbl_gait_planner'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/config/studies', sorted(glob('config/studies/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='spejbl_gait_planner developers',
    maintainer_email='dev@spejbl-gait.invalid',
    description='Optimal cyclic walking gait planner for the SPEJBL 3D biped.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'gait_planner_node = spejbl_gait_planner.ros.node:main',
            'gait_walker_node = spejbl_gait_planner.ros.walker_node:main',
            'spejbl-gait = spejbl_gait_planner.cli.main:main',
        ],
    },
)

"""ament_python build for duaxel_control."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'duaxel_control'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'benchmarks']),
    data_files=[
        # The ament index marker is what lets `ros2 run` and ament_index_python find us.
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + PACKAGE + '/config/campaigns', glob('config/campaigns/*.yaml')),
        ('share/' + PACKAGE + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='duaxel_control maintainers',
    maintainer_email='maintainers@duaxel-control.invalid',
    description='Roll-compensated passive-steering control for the DuAxel rover.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'duaxel_controller = duaxel_control.controller_node:main',
            'duaxel_sim = duaxel_control.sim.sim_node:main',
            'duaxel_experiment = duaxel_control.sim.experiment:main',
            'duaxel_path_follower = duaxel_control.path_follower_node:main',
        ],
    },
)

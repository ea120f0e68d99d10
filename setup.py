"""Install fes_sim in the layout `ros2 run` expects (ament_python)."""
from glob import glob
import os
import sysconfig

from setuptools import find_packages, setup

package_name = 'fes_sim'
# site-packages relative to the install prefix: where fes_sim-gymnasium.pth goes,
# which registers the Gymnasium environments when Gymnasium is imported
# (fes_sim_gymnasium.py; Gymnasium 1.x reads no entry points).
site_packages = os.path.relpath(sysconfig.get_path('purelib'), sysconfig.get_path('data'))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # The Gymnasium hook, beside the package: the .pth imports it at every start.
    py_modules=['fes_sim_gymnasium'],
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         [p for p in glob('config/*') if os.path.isfile(p)]),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
        (site_packages, ['fes_sim-gymnasium.pth']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fes_sim developers',
    maintainer_email='fes_sim@example.com',
    description='FES co-simulation: DEMAR muscle model and Human 36 body, ROS 2 Jazzy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fes-sim = fes_sim.cli.main:console_main',
            # The co-simulation's nodes (`ros2 run fes_sim <name>`).
            'coordinator = fes_sim.ros.nodes.coordinator:main',
            'stimulator = fes_sim.ros.nodes.stimulator:main',
            'muscles = fes_sim.ros.nodes.muscles:main',
            'body = fes_sim.ros.nodes.body:main',
            'recorder = fes_sim.ros.nodes.recorder:main',
            'pid_controller = fes_sim.ros.nodes.controller:main',
        ],
        # Gymnasium 0.26-0.29 load these; 1.x through fes_sim-gymnasium.pth.
        'gymnasium.envs': ['fes_sim = fes_sim_gymnasium:register_envs'],
    },
)

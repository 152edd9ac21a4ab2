from glob import glob

from setuptools import find_packages, setup

package_name = 'tiltwing_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.*')),
        # The workspace-wide parameter files live in the top-level config/ folder.
        ('share/' + package_name + '/config', glob('../../config/sim*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Tiltwing maintainers',
    maintainer_email='maintainers@tiltwing.invalid',
    description='Simulated plant of the tiltwing robot: Scotch-yoke flapping mechanism, BLDC drive, passive wing pitch, quasi-steady blade-element aerodynamics, rig and free-flight bodies.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = tiltwing_sim.sim_node:main',
            'aero_study = tiltwing_sim.aero_study:main',
            'ground_study = tiltwing_sim.ground_study:main',
            'rig_experiments = tiltwing_sim.rig_experiments:main',
        ],
    },
)

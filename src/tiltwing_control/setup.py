from glob import glob

from setuptools import find_packages, setup

package_name = 'tiltwing_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.*')),
        # The workspace-wide parameter files live in the top-level config/ folder.
        ('share/' + package_name + '/config', glob('../../config/control*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Tiltwing maintainers',
    maintainer_email='maintainers@tiltwing.invalid',
    description='Control stack of the tiltwing robot: wing-synchronisation PLL, mode manager with per-mode mixers, dihedral P-servo.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wing_sync = tiltwing_control.wing_sync_node:main',
            'mode_manager = tiltwing_control.mode_manager_node:main',
            'dihedral_servo = tiltwing_control.dihedral_servo_node:main',
            'attitude_controller = tiltwing_control.attitude_node:main',
            'mission = tiltwing_control.mission_node:main',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'tiltwing_hal'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.*')),
        # The workspace-wide parameter files live in the top-level config/ folder.
        ('share/' + package_name + '/config', glob('../../config/hal*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Tiltwing maintainers',
    maintainer_email='maintainers@tiltwing.invalid',
    description='Hardware abstraction of the tiltwing robot: TLE493D-A2B6 wing-angle sensor driver and PCA9685 ESC/servo output, with register-level emulators.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wing_angle_sensor = tiltwing_hal.wing_angle_sensor_node:main',
            'actuator_output = tiltwing_hal.actuator_output_node:main',
            'wing_angle_calibrate = tiltwing_hal.calibrate_cli:main',
            'pca9685_oscillator = tiltwing_hal.oscillator_cli:main',
        ],
    },
)

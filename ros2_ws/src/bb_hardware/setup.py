from glob import glob

from setuptools import find_packages, setup

package_name = 'bb_hardware'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='balancebot maintainers',
    maintainer_email='maintainers@balancebot.dev',
    description='Drivers of the real robot: MPU-6050 over I2C, H-bridge motors and quadrature '
                'encoders on GPIO, and their emulation against the simulator.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'mpu6050_node = bb_hardware.mpu6050_node:main',
            'motor_driver_node = bb_hardware.motor_driver_node:main',
            'encoder_gpio_node = bb_hardware.encoder_gpio_node:main',
        ],
    },
)

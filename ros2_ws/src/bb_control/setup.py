from glob import glob

from setuptools import find_packages, setup

package_name = 'bb_control'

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
    description='Balance controller (PID and LQR, switchable at run time) with gains designed from the physical model.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'lqr_node = bb_control.controller_node:main_lqr',
            'pid_node = bb_control.controller_node:main_pid',
        ],
        # The same nodes as components, by executable name (bb_bringup.container).
        'bb_components': [
            'lqr_node = bb_control.controller_node:lqr_component',
            'pid_node = bb_control.controller_node:pid_component',
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'bb_sim'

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
    description='PyBullet simulation of the report\'s two-wheeled balancing robot: DC gearmotors, ground truth, /clock.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim_node = bb_sim.sim_node:main',
        ],
        # The same nodes as components, by executable name (bb_bringup.container).
        'bb_components': [
            'sim_node = bb_sim.sim_node:SimNode',
        ],
    },
)

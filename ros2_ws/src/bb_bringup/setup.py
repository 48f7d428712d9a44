from glob import glob

from setuptools import find_packages, setup

package_name = 'bb_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='balancebot maintainers',
    maintainer_email='maintainers@balancebot.dev',
    description='How the balancebot graph is started: the launcher library, the graph definition, the batch path.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        'foxglove_bridge = bb_bringup.foxglove_bridge:main',
        'component_container = bb_bringup.container:main',
    ]},
)

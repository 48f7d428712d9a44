from glob import glob

from setuptools import find_packages, setup

package_name = 'bb_kalman'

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
    description='Tilt estimation: the seed 2-state Kalman filter, a complementary filter and a full-state model Kalman filter, publishing /tilt.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'kalman_node = bb_kalman.kalman_node:main',
            'complementary_node = bb_kalman.complementary_node:main',
            'model_kalman_node = bb_kalman.model_kalman_node:main',
        ],
        # The same nodes as components, by executable name (bb_bringup.container).
        'bb_components': [
            'kalman_node = bb_kalman.kalman_node:KalmanNode',
            'complementary_node = bb_kalman.complementary_node:ComplementaryNode',
            'model_kalman_node = bb_kalman.model_kalman_node:ModelKalmanNode',
        ],
    },
)

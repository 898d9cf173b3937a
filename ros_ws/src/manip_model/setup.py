from glob import glob

from setuptools import find_packages, setup

package_name = 'manip_model'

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
    maintainer='FTC team',
    maintainer_email='ftc@example.com',
    description='ROS-free model of the two-link arm of the paper: M, C, g, forward dynamics, energy, RK4, desired trajectory.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)

from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_controller'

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
    description='Fault-tolerant controllers (PD + compensation, PD + SMC) with delay compensation.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = ftc_controller.controller_node:main',
        ],
    },
)

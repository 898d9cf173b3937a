from glob import glob

from setuptools import find_packages, setup

package_name = 'fault_observer'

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
    description='Adaptive fault observer (eq. 5, 10) with LMI gain design (eq. 9).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'observer_node = fault_observer.observer_node:main',
            'design-gains = fault_observer.design_gains:main',
        ],
    },
)

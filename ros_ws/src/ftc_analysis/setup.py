from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/scenarios', glob('scenarios/*.yaml')),
        ('share/' + package_name + '/campaigns', glob('campaigns/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC team',
    maintainer_email='ftc@example.com',
    description='ROS-free reference simulation, bag metrics, figures and reports for the FTC experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ftc-sim = ftc_analysis.cli:sim_main',
            'ftc-report = ftc_analysis.report:main',
        ],
    },
)

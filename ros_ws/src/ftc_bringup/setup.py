from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/scenarios/paper', glob('scenarios/paper/*.yaml')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC team',
    maintainer_email='ftc@example.com',
    description='System runner, recorder, replay and bag recovery for the FTC experiments.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = ftc_bringup.recorder_node:main',
            'ftc-run = ftc_bringup.runner:main',
            'ftc-replay = ftc_bringup.replay:main',
            'ftc-bag = ftc_bringup.bagtool:main',
            'ftc-params = ftc_bringup.paramdocs:main',
            'ftc-flood = ftc_bringup.flood:main',
            'ftc-layout = ftc_bringup.foxglove_layout:main',
            'live_view = ftc_bringup.live_view:main',
        ],
    },
)

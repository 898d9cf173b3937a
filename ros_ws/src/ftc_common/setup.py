from setuptools import find_packages, setup

package_name = 'ftc_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='FTC team',
    maintainer_email='ftc@example.com',
    description='Shared rclpy plumbing of the FTC nodes: typed parameter declaration, diagnostics, stamps, the node main loop.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)

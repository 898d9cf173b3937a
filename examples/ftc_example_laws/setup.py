from setuptools import find_packages, setup

package_name = 'ftc_example_laws'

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
    description='A control law (computed torque with fault compensation) and a fault observer '
                '(generalized momentum) of their own package.',
    license='Apache-2.0',
    entry_points={
        # the controller node, ftc-sim, campaigns and the report find the law by this name
        'ftc_controller.laws': [
            'computed_torque = ftc_example_laws.computed_torque:ComputedTorque',
            'broken_example = ftc_example_laws.computed_torque:RaisingLaw',
            'broken_compiled_example = ftc_example_laws.computed_torque:FailingCompiledLaw',
        ],
        # the observer node, ftc-sim and campaigns find the design by this name
        'fault_observer.designs': [
            'momentum = ftc_example_laws.momentum_observer:MomentumObserver',
            'broken_example = ftc_example_laws.momentum_observer:RaisingObserver',
        ],
    },
)

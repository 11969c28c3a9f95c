from setuptools import find_packages, setup

package_name = 'catheter_harness'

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
    maintainer='Catheter teleoperation maintainers',
    maintainer_email='maintainers@catheter-teleop.org',
    description=("Runs the stack's entry points as processes in a ROS domain of their own and watches them "
                 "from a private node: the demo's, the tests' and the benches' harness."),
    license='Apache-2.0',
)

from setuptools import find_packages, setup

package_name = 'catheter_link'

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
    description="The operator link: the operator's host and the robot's joined over Zenoh with mutual TLS "
                'and access control, DDS local on each (link_node, make_certs).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'link_node = catheter_link.link_node:main',
            'make_certs = catheter_link.certs:main',
        ],
    },
)

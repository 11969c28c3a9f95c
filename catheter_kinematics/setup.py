from glob import glob

from setuptools import find_packages, setup

package_name = 'catheter_kinematics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Catheter teleoperation maintainers',
    maintainer_email='maintainers@catheter-teleop.org',
    description='Constant-curvature model of the multi-segment tendon-driven catheter, resolved-rate control, and kinematics_node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'kinematics_node = catheter_kinematics.kinematics_node:main',
            'calibrate_transmission = catheter_kinematics.calibrate_transmission:main',
        ],
    },
)

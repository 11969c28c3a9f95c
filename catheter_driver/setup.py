from glob import glob

from setuptools import find_packages, setup

package_name = 'catheter_driver'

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
    description='Dynamixel XL-330 driver node over dynamixel-sdk, and a Protocol 2.0 servo emulator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'driver_node = catheter_driver.driver_node:main',
            'dxl_emulator = catheter_driver.dxl_emulator:main',
        ],
    },
)

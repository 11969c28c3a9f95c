from glob import glob

from setuptools import find_packages, setup

package_name = 'catheter_common'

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
    description='Node plumbing of the catheter stack: entry, parameters, diagnostics, '
                'discovery, QoS, joint vectors and the names of the topic contract.',
    license='Apache-2.0',
)

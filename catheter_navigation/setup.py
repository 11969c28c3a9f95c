from glob import glob

from setuptools import find_packages, setup

package_name = 'catheter_navigation'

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
    description='Vessel maps and autonomous cannulation of branches (the cannulate action).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'navigator_node = catheter_navigation.navigator_node:main',
            'import_scene = catheter_navigation.import_scene:main',
        ],
    },
)

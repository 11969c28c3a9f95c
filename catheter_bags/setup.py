from setuptools import find_packages, setup

package_name = 'catheter_bags'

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
    description="Recording and replay of the stack's topics as rosbag2 bags (bag_record, bag_play), without rosbag2.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_record = catheter_bags.bag_record:main',
            'bag_play = catheter_bags.bag_play:main',
        ],
    },
)

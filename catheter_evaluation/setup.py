from setuptools import find_packages, setup

package_name = 'catheter_evaluation'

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
    description='make eval: the navigator against a kinematic baseline on generated anatomies, offline.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'catheter_eval = catheter_evaluation.evaluate:main',
        ],
    },
)

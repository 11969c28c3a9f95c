
from setuptools import find_packages, setup

package_name = 'catheter_bringup'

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
    description='What starts a graph: the demo on the simulator, the graph around a real handle, the scripted clinician and the task scoring.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'catheter_demo = catheter_bringup.demo:main',
            'catheter_handle = catheter_bringup.handle:main',
            'task_node = catheter_bringup.scoring.task_node:main',
            'scripted_operator = catheter_bringup.scripted.scripted_operator_node:main',
        ],
    },
)

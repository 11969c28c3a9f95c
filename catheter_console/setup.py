from setuptools import find_packages, setup

package_name = 'catheter_console'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the page itself (HTML, JS, CSS); three.js is fetched at setup into share/catheter_console/three
    package_data={package_name: ['web/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Catheter teleoperation maintainers',
    maintainer_email='maintainers@catheter-teleop.org',
    description="The operator's console in a browser: the catheter in the vessel map, wall force, "
                'task, teleop and handle state, e-stop and cannulate controls.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'catheter_console = catheter_console.console_node:main',
        ],
    },
)

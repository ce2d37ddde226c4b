from glob import glob

from setuptools import setup

package_name = 'utm_auv_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    package_data={package_name: ['config/*.yaml', 'missions/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob(package_name + '/config/*.yaml')),
        ('share/' + package_name + '/missions', glob(package_name + '/missions/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UTM-AUV maintainers',
    maintainer_email='maintainers@utm-auv.example.org',
    description='Speed, heading and depth controllers and the mission node',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'speed_controller = utm_auv_control.speed_node:main',
            'heading_controller = utm_auv_control.heading_node:main',
            'depth_controller = utm_auv_control.depth_node:main',
            'mission = utm_auv_control.mission_node:main',
        ],
    },
)

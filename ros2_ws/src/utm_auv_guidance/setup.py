from glob import glob

from setuptools import setup

package_name = 'utm_auv_guidance'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    package_data={package_name: ['config/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob(package_name + '/config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='UTM-AUV maintainers',
    maintainer_email='maintainers@utm-auv.example.org',
    description='Waypoint legs, dead reckoning and line-of-sight guidance (LOS, ILOS, ALOS)',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'guidance = utm_auv_guidance.guidance_node:main',
        ],
    },
)

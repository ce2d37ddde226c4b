from glob import glob

from setuptools import setup

package_name = 'utm_auv_campaign'

setup(
    name=package_name,
    version='0.1.0',
    packages=[package_name],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/campaigns', glob(package_name + '/campaigns/*.yaml')),
    ],
    package_data={package_name: ['campaigns/*.yaml']},
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='UTM-AUV maintainers',
    maintainer_email='maintainers@utm-auv.example.org',
    description='Monte Carlo campaigns of offline-graph missions, serial or on Dask',
    license='Apache-2.0',
)

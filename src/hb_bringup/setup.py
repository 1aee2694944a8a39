from glob import glob

from setuptools import find_packages, setup

package_name = 'hb_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='hbrig maintainers',
    maintainer_email='maintainers@hbrig.invalid',
    description='Launch files, parameter files and the composed rig container of the hydrostatic bearing rig.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rig_container = hb_common.entry:rig_container',
        ],
    },
)

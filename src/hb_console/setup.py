from glob import glob

from setuptools import find_packages, setup

package_name = 'hb_console'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='hbrig maintainers',
    maintainer_email='maintainers@hbrig.invalid',
    description='The live console of the rig: a Foxglove WebSocket server (topics, parameters, operator '
                'services) and the Foxglove layout.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'foxglove_server = hb_common.entry:foxglove_server',
            'write_layout = hb_console.layout:main',
        ],
    },
)

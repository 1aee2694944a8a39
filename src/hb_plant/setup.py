from setuptools import find_packages, setup

package_name = 'hb_plant'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='hbrig maintainers',
    maintainer_email='maintainers@hbrig.invalid',
    description='Simulated hydrostatic bearing rig (bearing, valves, load, sensor noise) on the rig topics.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_plant = hb_common.entry:sim_plant',
            'hardware_plant = hb_common.entry:hardware_plant',
            'rig_emulator = hb_common.entry:rig_emulator',
            'make_link_key = hb_plant.link_key:main',
        ],
    },
)

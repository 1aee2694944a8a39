from setuptools import find_packages, setup

package_name = 'hb_bag'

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
    description='Bags of the rig: MCAP writer/reader, the bag recorder node, QoS matching, recovery, replay.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_recorder = hb_common.entry:bag_recorder',
            'bag_recover = hb_bag.recovery:main',
            'bag_replay = hb_common.entry:bag_replay',
            'export_load = hb_bag.load_table:main',
        ],
    },
)

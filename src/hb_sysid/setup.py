from setuptools import find_packages, setup

package_name = 'hb_sysid'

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
    description='System identification of the rig: excitation signals and node, the valve fit, its reports.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'valve_excitation = hb_common.entry:valve_excitation',
            'identify_valve = hb_sysid.identify_valve_cli:main',
            'identify_film = hb_sysid.identify_film_cli:main',
        ],
    },
)

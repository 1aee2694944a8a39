from setuptools import find_packages, setup

package_name = 'hb_model'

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
    description='Physics of the hydrostatic bearing rig: bearing model (paper Eq. 1-8, Table 1), valve model (Eq. 12), load profiles, ZOH discretisation.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)

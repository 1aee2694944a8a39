from setuptools import find_packages, setup

package_name = 'hb_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='hbrig maintainers',
    maintainer_email='maintainers@hbrig.invalid',
    description='Shared helpers of the hydrostatic bearing rig packages.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)

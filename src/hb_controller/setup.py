from setuptools import find_packages, setup

package_name = 'hb_controller'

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
    description='State-feedback controller of the hydrostatic bearing (pole placement on the discretised model, integral action, load feedforward).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sfc_controller = hb_common.entry:sfc_controller',
            'design_tool = hb_controller.design_tool:main',
        ],
    },
)

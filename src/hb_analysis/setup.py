from setuptools import find_packages, setup

package_name = 'hb_analysis'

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
    description='Analysis without ROS: the in-process rig loop, step metrics and plots, the controller comparison, the paper-claims report.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'compare_controllers = hb_analysis.comparison:main',
            'paper_claims_report = hb_analysis.paper_claims:main',
        ],
    },
)

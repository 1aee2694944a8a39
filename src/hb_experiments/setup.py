from setuptools import find_packages, setup

package_name = 'hb_experiments'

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
    description='Experiment runners: rig nodes as processes, recorded; the step-load and valve experiments, controller replay, the DDS cross-check, bag reports.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'step_load_experiment = hb_experiments.step_load:main',
            'valve_identification_experiment = hb_experiments.valve_experiment:main',
            'film_identification_experiment = hb_experiments.film_experiment:main',
            'controller_replay = hb_experiments.controller_replay:main',
            'dds_cross_check = hb_experiments.cross_check:main',
            'bag_report = hb_experiments.bag_report:main',
            'commission = hb_experiments.commission:main',
        ],
    },
)
